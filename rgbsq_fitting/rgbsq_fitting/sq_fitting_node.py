"""sq_fitting_node: one superquadric per instance cloud.

Subscribes  instance_clouds (rgbsq_msgs/InstanceCloudArray)
Publishes   superquadrics (rgbsq_msgs/SuperquadricArray, world frame)
            superquadric_markers (visualization_msgs/MarkerArray: SQ meshes coloured by quality)
Serves      fit_superquadrics (rgbsq_msgs/srv/FitSuperquadrics)

Bad clouds (empty, too few points, NaN, huge) are reported per instance; the others are still
fitted. A request that arrives while a fit is running is answered at once with success=false.
With ``floor_weight`` > 0 the refinement keeps the SQs out of the source bin's floor
(``cell_config``): from one camera no object's underside is seen, and a fit may sink through
it. Off by default in the cell (README, "Floor term").

With ``reuse_unchanged_fits`` an instance whose view has not changed since an earlier request
fitted it (same footprint, same depths in and around it: :mod:`rgbsq.fitting.reuse`) gets that
fit back instead of a new one (status ``reused``); in the cell most objects stay put between
picks. A request with ``refit_all`` (the planner passes PlanGrasp's ``refit``), or a change of
a reuse or a fitter parameter, forgets every fit.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from rgbsq.fitting.pipeline import METHODS as FIT_METHODS
from rgbsq.fitting.pipeline import MONOCULAR_OUTLIER_STD_RATIO, FitterConfig, SceneFitter
from rgbsq.fitting.reuse import ReuseConfig
from rgbsq.geometry import transform_points
from rgbsq.rosconv import pointcloud2_to_xyz, superquadric_to_msg, transform_msg_to_matrix
from rgbsq.rosconv.markers import superquadric_markers
from rgbsq.sim.config import CellConfig
from rgbsq_msgs.msg import InstanceCloudArray, InstanceFitStatus, StageTiming, SuperquadricArray
from rgbsq_msgs.srv import FitSuperquadrics


def _descriptor(description: str, **kwargs) -> ParameterDescriptor:
    return ParameterDescriptor(description=description, **kwargs)


class SqFittingNode(Node):
    """Thin ROS wrapper around :class:`rgbsq.fitting.pipeline.SceneFitter`."""

    def __init__(self, **kwargs) -> None:
        super().__init__("sq_fitting_node", **kwargs)
        self.declare_parameter(
            "method", "full", _descriptor("fitting method: " + ", ".join(FIT_METHODS))
        )
        self.declare_parameter(
            "checkpoint_dir",
            "",
            _descriptor(
                "folder of the sqnet_*.pt checkpoints; '' = the committed models", read_only=True
            ),
        )
        self.declare_parameter(
            "min_points",
            50,
            _descriptor("instances with fewer observed points are reported, not fitted"),
        )
        self.declare_parameter(
            "max_extent_m",
            0.6,
            _descriptor("instances whose cloud is larger than this [m] are reported, not fitted"),
        )
        self.declare_parameter(
            "refine_workers",
            2,
            _descriptor(
                "instances refined at once (threads); 1 refines one after the other",
                integer_range=[IntegerRange(from_value=1, to_value=16, step=1)],
            ),
        )
        self.declare_parameter(
            "second_look_deg",
            0.0,
            _descriptor(
                "the network also predicts from each cloud turned by this angle about the "
                "viewing ray and the refinement screens both guesses [deg]; 0: one look "
                "(the default: faster in the cell, where the second look gained no picks)",
                floating_point_range=[
                    FloatingPointRange(from_value=0.0, to_value=359.0, step=0.0)
                ],
            ),
        )
        self.declare_parameter(
            "cell_config",
            "",
            _descriptor(
                "YAML of the cell layout whose source bin floor the fits may not pass through "
                "(as the grasp planner's); '' = the simulated cell's defaults",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "floor_weight",
            0.0,
            _descriptor(
                "weight of the refinement's floor term, which keeps the SQs out of the source "
                "bin floor (rgbsq.fitting.optim_fitter; eval fit uses 2); 0, the default: the "
                "floor is ignored (the planner's support step trims to it)",
                floating_point_range=[
                    FloatingPointRange(from_value=0.0, to_value=100.0, step=0.0)
                ],
            ),
        )
        self.declare_parameter(
            "outlier_std_ratio",
            MONOCULAR_OUTLIER_STD_RATIO,
            _descriptor(
                "statistical outlier removal before the network: a point goes when its mean "
                "distance to its 20 nearest neighbours exceeds the cloud's mean by this many "
                "standard deviations (lower removes more): 2 for a monocular depth estimate "
                "(Depth Pro), whose silhouettes are smeared; 5 for a depth sensor (ToF)",
                floating_point_range=[
                    FloatingPointRange(from_value=0.5, to_value=100.0, step=0.0)
                ],
            ),
        )
        self.declare_parameter(
            "reuse_unchanged_fits",
            True,
            _descriptor(
                "hand back an earlier request's fit of an instance whose view is unchanged "
                "(rgbsq.fitting.reuse); false: fit every instance of every request"
            ),
        )
        self.declare_parameter(
            "reuse_depth_tol_m",
            ReuseConfig().depth_tol_m,
            _descriptor(
                "a reused fit's view may differ by this much in depth, cell by cell [m]",
                floating_point_range=[FloatingPointRange(from_value=0.0, to_value=0.05, step=0.0)],
            ),
        )
        self.declare_parameter(
            "reuse_max_reuses",
            ReuseConfig().max_reuses,
            _descriptor(
                "one fit serves at most this many later requests, then it is fitted again",
                integer_range=[IntegerRange(from_value=1, to_value=1000, step=1)],
            ),
        )
        self.declare_parameter("publish_markers", True, _descriptor("publish RViz SQ meshes"))
        self.declare_parameter(
            "subscribe_clouds",
            True,
            _descriptor(
                "fit every InstanceCloudArray on instance_clouds (streaming); false when "
                "fits are requested through fit_superquadrics only",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "busy_wait_s",
            5.0,
            _descriptor(
                "a fit_superquadrics request waits this long for a running fit, then fails",
                floating_point_range=[
                    FloatingPointRange(from_value=0.0, to_value=600.0, step=0.0)
                ],
            ),
        )
        self.add_on_set_parameters_callback(self._validate_parameters)

        cell_path = self.get_parameter("cell_config").value
        cell = CellConfig.from_yaml(cell_path) if cell_path else CellConfig()
        # the source bin's inner floor in the world frame, [n, d] with n = +z
        self._floor_world = np.r_[0.0, 0.0, 1.0, -float(cell.source_bin.T_world_bin[2, 3])]
        self._fitters: dict[str, SceneFitter] = {}
        default = self._fitter(self.get_parameter("method").value)  # load the model at start
        self._busy = threading.Lock()
        work_group = MutuallyExclusiveCallbackGroup()
        service_group = ReentrantCallbackGroup()
        self._sq_pub = self.create_publisher(SuperquadricArray, "superquadrics", 10)
        self._marker_pub = self.create_publisher(MarkerArray, "superquadric_markers", 2)
        if self.get_parameter("subscribe_clouds").value:
            self.create_subscription(
                InstanceCloudArray,
                "instance_clouds",
                self._on_clouds,
                QoSProfile(depth=2, reliability=ReliabilityPolicy.RELIABLE),
                callback_group=work_group,
            )
        self.create_service(
            FitSuperquadrics,
            "fit_superquadrics",
            self._on_fit_request,
            callback_group=service_group,
        )
        self.get_logger().info(f"ready (method={default.config.method})")

    def _fitter(self, method: str) -> SceneFitter:
        """The fitter of ``method`` (created on first use; each loads its own checkpoint)."""
        if method not in self._fitters:
            self._fitters[method] = SceneFitter(
                FitterConfig(
                    method=method,
                    checkpoint_dir=self.get_parameter("checkpoint_dir").value or None,
                    min_points=self.get_parameter("min_points").value,
                    max_extent=self.get_parameter("max_extent_m").value,
                    refine_workers=self.get_parameter("refine_workers").value,
                    second_look_deg=self.get_parameter("second_look_deg").value,
                    floor_weight=float(self.get_parameter("floor_weight").value),
                    outlier_std_ratio=float(self.get_parameter("outlier_std_ratio").value),
                    reuse=self._reuse_config(),
                )
            )
        return self._fitters[method]

    def _reuse_config(self) -> ReuseConfig | None:
        if not self.get_parameter("reuse_unchanged_fits").value:
            return None
        return ReuseConfig(
            depth_tol_m=float(self.get_parameter("reuse_depth_tol_m").value),
            max_reuses=int(self.get_parameter("reuse_max_reuses").value),
        )

    def _validate_parameters(self, params) -> SetParametersResult:
        for param in params:
            if param.name == "method" and param.value not in FIT_METHODS:
                return SetParametersResult(
                    successful=False, reason=f"method {param.value!r} not in {list(FIT_METHODS)}"
                )
            if param.name == "min_points" and not 1 <= param.value <= 100000:
                return SetParametersResult(successful=False, reason="min_points in 1..100000")
            if param.name == "max_extent_m" and not 0.01 <= param.value <= 5.0:
                return SetParametersResult(successful=False, reason="max_extent_m in 0.01..5")
            if param.name == "refine_workers" and not 1 <= param.value <= 16:
                return SetParametersResult(successful=False, reason="refine_workers in 1..16")
            if param.name == "second_look_deg" and not 0.0 <= param.value <= 359.0:
                return SetParametersResult(successful=False, reason="second_look_deg in 0..359")
            if param.name == "floor_weight" and not 0.0 <= param.value <= 100.0:
                return SetParametersResult(successful=False, reason="floor_weight in 0..100")
            if param.name == "outlier_std_ratio" and not 0.5 <= param.value <= 100.0:
                return SetParametersResult(
                    successful=False, reason="outlier_std_ratio in 0.5..100"
                )
            if param.name == "reuse_depth_tol_m" and not 0.0 <= param.value <= 0.05:
                return SetParametersResult(successful=False, reason="reuse_depth_tol_m in 0..0.05")
            if param.name == "reuse_max_reuses" and not 1 <= param.value <= 1000:
                return SetParametersResult(successful=False, reason="reuse_max_reuses in 1..1000")
        rebuild = (
            "min_points",
            "max_extent_m",
            "refine_workers",
            "second_look_deg",
            "floor_weight",
            "outlier_std_ratio",
            "reuse_unchanged_fits",
            "reuse_depth_tol_m",
            "reuse_max_reuses",
        )
        if any(p.name in rebuild for p in params):
            self._fitters.clear()  # rebuilt with the new values on next use
        return SetParametersResult(successful=True)

    # -- callbacks -----------------------------------------------------------------------------
    def _on_clouds(self, msg: InstanceCloudArray) -> None:
        if not self._busy.acquire(blocking=False):
            self.get_logger().warn(
                "fit in progress; dropping an InstanceCloudArray", throttle_duration_sec=5.0
            )
            return
        try:
            self._fit_and_publish(msg, method="")
        except Exception as error:  # keep the node alive on any bad input
            self.get_logger().error(f"fitting failed: {error}")
        finally:
            self._busy.release()

    def _on_fit_request(self, request, response):
        wait_s = float(self.get_parameter("busy_wait_s").value)
        if not self._busy.acquire(timeout=wait_s):
            response.success = False
            response.message = f"busy: another fit is still running after {wait_s:.1f} s; retry"
            return response
        try:
            result = self._fit_and_publish(
                request.clouds, method=request.method, refit_all=request.refit_all
            )
            response.superquadrics, response.statuses, response.timings = result
            fitted = sum(s.success for s in response.statuses)
            reused = sum(s.reused for s in response.statuses)
            response.success = True
            response.message = (
                f"fitted {fitted} of {len(response.statuses)} instances ({reused} reused)"
            )
            self.get_logger().info(response.message)
        except Exception as error:
            response.success = False
            response.message = f"fitting failed: {error}"
            self.get_logger().error(response.message)
        finally:
            self._busy.release()
        return response

    # -- work ----------------------------------------------------------------------------------
    def _fit_and_publish(self, msg: InstanceCloudArray, method: str, refit_all: bool = False):
        if method and method not in FIT_METHODS:
            raise ValueError(f"unknown method {method!r}; allowed: {list(FIT_METHODS)}")
        started = time.perf_counter()
        T_world_camera = transform_msg_to_matrix(msg.world_from_camera)
        world_frame = msg.world_from_camera.header.frame_id or "world"
        camera_origin_world = T_world_camera[:3, 3].copy()
        inputs = []
        for instance in msg.instances:
            points_camera = pointcloud2_to_xyz(instance.cloud).astype(np.float64)
            finite = np.all(np.isfinite(points_camera), axis=1)
            points_world = np.full_like(points_camera, np.nan)
            if finite.any():
                points_world[finite] = transform_points(T_world_camera, points_camera[finite])
            inputs.append((instance.instance_id, points_world, camera_origin_world))
        convert_s = time.perf_counter() - started
        fitter = self._fitter(method or self.get_parameter("method").value)
        if refit_all:
            fitter.forget()
        fits = fitter.fit_instances(inputs, floor=self._floor_world)

        header = Header(stamp=msg.header.stamp, frame_id=world_frame)
        array = SuperquadricArray(header=header)
        statuses, shown = [], []
        stage_totals: dict[str, float] = {"convert": convert_s}
        for fit in fits:
            ok = fit.superquadric is not None
            statuses.append(
                InstanceFitStatus(
                    instance_id=fit.instance_id,
                    success=ok,
                    reason="" if ok else str(fit.error),
                    reused=fit.reused,
                )
            )
            for stage, ms in fit.timings_ms.items():
                stage_totals[stage] = stage_totals.get(stage, 0.0) + 1e-3 * ms
            if ok:
                array.superquadrics.append(
                    superquadric_to_msg(
                        fit.superquadric, fit.instance_id, header, fit.quality, fit.n_points
                    )
                )
                shown.append((fit.instance_id, fit.superquadric, fit.quality))
        self._sq_pub.publish(array)
        if self.get_parameter("publish_markers").value:
            self._marker_pub.publish(superquadric_markers(header, shown))
        timings = [StageTiming(stage=k, seconds=float(v)) for k, v in stage_totals.items()]
        timings.append(StageTiming(stage="total", seconds=time.perf_counter() - started))
        return array, statuses, timings


def main(args=None) -> None:
    rclpy.init(args=args)
    node = None
    try:
        node = SqFittingNode()
        executor = MultiThreadedExecutor(num_threads=3)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
