"""grasp_planner_node: SQ-guided grasps for the next pick (the paper's section III-D).

Serves      plan_grasp (rgbsq_msgs/srv/PlanGrasp): one fresh pass through the graph — calls
            detect_instances (an image taken after the request), fit_superquadrics, then plans.
Publishes   grasp_candidates (rgbsq_msgs/GraspArray, ranked, world frame)
            grasp_markers (visualization_msgs/MarkerArray: chosen grasp + alternatives)
Subscribes  /joint_states (IK seed: the solution nearest the current arm configuration)

Failures (no objects, nothing reachable, stale image, a node missing, busy) are answered with
success=false and the reason, within the configured timeouts.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import KeyValue
from geometry_msgs.msg import PoseStamped, Vector3
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from rgbsq.geometry import as_transform, transform_points
from rgbsq.grasping import GraspPlannerConfig, GripperGeometry
from rgbsq.grasping.baselines import planner_class
from rgbsq.grasping.scene_assembly import (
    MIN_DEPTH_COVERAGE,
    bin_geometry_from_config,
    planning_inputs,
)
from rgbsq.planners import PLANNER_KINDS
from rgbsq.robot import ur5e
from rgbsq.rosconv import (
    finite_xyz_or_empty,
    matrix_to_pose,
    msg_to_superquadric,
    pointcloud2_to_xyz,
    transform_msg_to_matrix,
    xyz_to_pointcloud2,
)
from rgbsq.rosconv.markers import grasp_markers
from rgbsq.sim.config import CellConfig
from rgbsq_grasping.joint_state_listener import JointStateListener
from rgbsq_grasping.service_calls import ServiceCallError, call_service
from rgbsq_msgs.msg import GraspArray, GraspCandidate, StageTiming
from rgbsq_msgs.srv import DetectInstances, FitSuperquadrics, PlanGrasp


def _range(low: float, high: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=low, to_value=high, step=0.0)]


def candidate_to_msg(candidate, header: Header) -> GraspCandidate:
    msg = GraspCandidate()
    msg.tcp_pose = PoseStamped(header=header, pose=matrix_to_pose(candidate.T_world_tcp))
    msg.width = float(candidate.opening)
    approach = np.asarray(candidate.approach, dtype=float)
    msg.approach = Vector3(x=float(approach[0]), y=float(approach[1]), z=float(approach[2]))
    msg.quality = float(candidate.quality)  # NaN: no quality (baseline planners)
    msg.top_down_score = float(candidate.top_down)
    msg.distance_to_com = float(candidate.com_distance)
    msg.target_instance_id = int(candidate.instance_id)
    msg.source = str(candidate.source)
    return msg


def _detail(parent: str, stages) -> list[StageTiming]:
    """A called node's own stage timings as ``parent/stage`` entries (its ``total`` dropped):
    they break the parent's wall time down and are not summed into the time buckets."""
    return [
        StageTiming(stage=f"{parent}/{t.stage}", seconds=float(t.seconds))
        for t in stages
        if t.stage != "total"
    ]


class GraspPlannerNode(Node):
    """Thin ROS wrapper around :class:`rgbsq.grasping.GraspPlanner` and its baselines."""

    def __init__(self, **kwargs) -> None:
        super().__init__("grasp_planner_node", **kwargs)
        d = ParameterDescriptor
        self.declare_parameter(
            "planner",
            "sq",
            d(
                description="sq (superquadric grasps) | obb | obb_top | centroid (baselines, "
                "rgbsq.grasping.baselines)",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "cell_config",
            "",
            d(
                description="YAML of the cell layout (robot base, source bin); '' = defaults",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "world_frame", "world", d(description="planning frame", read_only=True)
        )
        self.declare_parameter(
            "sigma",
            0.5,
            d(
                description="quality gate: keep grasps whose contact regions have mean C > sigma",
                floating_point_range=_range(0.0, 1.0),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "quality_scale_m",
            0.005,
            d(
                description="d scale of the per-point SQ quality C = exp(-d / scale) [m]",
                floating_point_range=_range(0.0005, 0.1),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "min_depth_coverage",
            MIN_DEPTH_COVERAGE,
            d(
                description="instances whose measured points are fewer than this share of "
                "their mask pixels (transparent, shiny) are obstacles, not grasp targets",
                floating_point_range=_range(0.0, 1.0),
            ),
        )
        self.declare_parameter(
            "rest_on_support",
            True,
            d(
                description="complete each SQ whose axis is near vertical down to the bin floor "
                "or the object under it, through space the camera cannot see (an upright can "
                "seen from above is a floating disc otherwise), and trim one that sinks into the "
                "floor back to it; see rgbsq.grasping.support",
            ),
        )
        self.declare_parameter(
            "join_parts",
            True,
            d(
                description="an instance whose points lie mostly inside a larger instance's SQ "
                "is a part of it (a crease cut one object in two); see rgbsq.grasping.parts",
            ),
        )
        self.declare_parameter(
            "unsegmented_obstacles",
            True,
            d(
                description="keep the gripper off the bin content in no instance (the "
                "detection's unsegmented points: pieces the masks dropped, objects a mask "
                "backend missed); see rgbsq.perception.unsegmented",
            ),
        )
        self.declare_parameter(
            "standoff_m",
            0.10,
            d(
                description="pre-grasp distance along -approach [m]",
                floating_point_range=_range(0.0, 0.5),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "lift_m",
            0.10,
            d(
                description="lift height checked for collisions after closing [m]",
                floating_point_range=_range(0.0, 0.5),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "max_tilt_deg",
            60.0,
            d(
                description="max angle between the approach and straight down [deg]",
                floating_point_range=_range(0.0, 180.0),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "gripper_padding_m",
            0.002,
            d(
                description="added on every side of the gripper's collision boxes [m]",
                floating_point_range=_range(0.0, 0.02),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "finger_clearance_m",
            0.004,
            d(
                description=(
                    "the fingers open wider than the SQ width + 10 mm, up to the stroke, to come"
                    " down this far beside the target's measured points [m]; 0 = no widening"
                ),
                floating_point_range=_range(0.0, 0.02),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "cloud_fallback",
            True,
            d(
                description=(
                    "objects with no valid SQ grasp whose SQ is a plate on the floor get"
                    " straight-down grasps read off their measured cloud, ranked after every SQ"
                    " grasp (an upright U-channel fitted as the plate of its inner floor)"
                ),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "box_fallback",
            True,
            d(
                description=(
                    "objects still left with no valid grasp get the SQ sampler's grasps on the"
                    " gravity-aligned box of their measured cloud (what the obb baseline plans"
                    " on), no quality gate, ranked after every other grasp"
                ),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "unexplained_share",
            1.0,
            d(
                description=(
                    "an SQ that leaves more than this share of its object's cloud farther than"
                    " unexplained_distance_m outside it does not describe the object: the object"
                    " gets the box fallback's grasps instead of SQ grasps (an L-bracket lying on"
                    " its side fitted as one arm's plate); 1.0 = never (the default: see the"
                    " README)"
                ),
                floating_point_range=_range(0.0, 1.0),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "unexplained_distance_m",
            0.010,
            d(
                description="see unexplained_share [m]",
                floating_point_range=_range(0.0, 0.1),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "cloud_fallback_max_top_m",
            0.02,
            d(
                description=(
                    "the cloud fallback serves only objects whose SQ top stands at most this"
                    " high above the bin floor [m]"
                ),
                floating_point_range=_range(0.0, 1.0),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "box_max_line_height",
            0.4,
            d(
                description=(
                    "on a cloud's box taller than 4 cm (box fallback, obb baseline), grasp lines"
                    " stay at or below this fraction of its half height above its centre: the"
                    " box's vertical sides are a guess, wrong near a round object's top"
                ),
                floating_point_range=_range(0.0, 0.99),
            ),
        )
        self.declare_parameter(
            "square_tol_deg",
            5.0,
            d(
                description=(
                    "grasps whose closing axis turns more than this off the faces at its"
                    " contacts rank after the square ones of their top-down tie group [deg];"
                    " 0 = no such tier"
                ),
                floating_point_range=_range(0.0, 90.0),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "voxel_size_m",
            0.005,
            d(
                description="voxel edge of the observed clouds in the planning scene [m]",
                floating_point_range=_range(0.002, 0.05),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "max_alternatives",
            10,
            d(
                description="ranked alternatives returned after the best grasp",
                integer_range=[IntegerRange(from_value=0, to_value=100, step=1)],
            ),
        )
        self.declare_parameter(
            "perception_timeout_s",
            30.0,
            d(
                description="how long to wait for detect_instances [s]",
                floating_point_range=_range(0.5, 600.0),
            ),
        )
        self.declare_parameter(
            "fitting_timeout_s",
            30.0,
            d(
                description="how long to wait for fit_superquadrics [s]",
                floating_point_range=_range(0.5, 600.0),
            ),
        )
        self.declare_parameter(
            "fitting_method",
            "",
            d(description="fitting method passed to fit_superquadrics ('' = the node's default)"),
        )

        p = self.get_parameter
        cell_path = p("cell_config").value
        self.cell = CellConfig.from_yaml(cell_path) if cell_path else CellConfig()
        self.T_world_base = np.asarray(self.cell.T_world_base, dtype=float)
        self.bin_geometry = bin_geometry_from_config(self.cell.source_bin)
        config = GraspPlannerConfig(
            sigma=p("sigma").value,
            standoff=p("standoff_m").value,
            lift=p("lift_m").value,
            max_tilt_deg=p("max_tilt_deg").value,
            voxel_size=p("voxel_size_m").value,
            finger_clearance=p("finger_clearance_m").value,
            cloud_fallback=p("cloud_fallback").value,
            cloud_fallback_max_top=p("cloud_fallback_max_top_m").value,
            box_fallback=p("box_fallback").value,
            unexplained_share=p("unexplained_share").value,
            unexplained_distance=p("unexplained_distance_m").value,
            square_tol_deg=p("square_tol_deg").value,
            box_max_line_height=p("box_max_line_height").value,
            gripper=GripperGeometry(padding=p("gripper_padding_m").value),
        )
        kind = p("planner").value
        if kind not in PLANNER_KINDS:
            raise ValueError(f"planner {kind!r} not in {PLANNER_KINDS}")
        self.planner = planner_class(kind)(config)
        self.world_frame = p("world_frame").value
        self._busy = threading.Lock()
        self._q_current: np.ndarray | None = None

        clients = ReentrantCallbackGroup()
        self._detect = self.create_client(
            DetectInstances, "detect_instances", callback_group=clients
        )
        self._fit = self.create_client(
            FitSuperquadrics, "fit_superquadrics", callback_group=clients
        )
        # on a node and executor of its own: see joint_state_listener for the measured cost of a
        # 50 Hz subscription on this node's multi-threaded executor
        self._joint_listener = JointStateListener(self, self._on_joint_states)
        self._grasp_pub = self.create_publisher(GraspArray, "grasp_candidates", 2)
        self._marker_pub = self.create_publisher(MarkerArray, "grasp_markers", 2)
        self.create_service(
            PlanGrasp, "plan_grasp", self._on_plan, callback_group=MutuallyExclusiveCallbackGroup()
        )
        self.get_logger().info(f"ready (planner={kind})")

    def destroy_node(self) -> None:
        self._joint_listener.destroy()
        super().destroy_node()

    def _on_joint_states(self, msg: JointState) -> None:
        names = list(msg.name)
        if all(n in names for n in ur5e.JOINT_NAMES):
            self._q_current = np.array([msg.position[names.index(n)] for n in ur5e.JOINT_NAMES])

    # -- the service ---------------------------------------------------------------------------
    def _on_plan(self, request, response):
        if not self._busy.acquire(blocking=False):
            response.success, response.message = False, "busy: a plan is in progress"
            return response
        try:
            self._plan(request, response)
        except ServiceCallError as error:
            response.success, response.message = False, str(error)
        except Exception as error:  # a bad scene must not take the planner down
            response.success, response.message = False, f"planning failed: {error}"
            self.get_logger().error(response.message)
        finally:
            self._busy.release()
        if not response.success:
            self.get_logger().warn(f"plan_grasp: {response.message}")
        return response

    def _plan(self, request, response) -> None:
        timings: list[StageTiming] = []
        started = time.perf_counter()

        detect_request = DetectInstances.Request(not_before=self.get_clock().now().to_msg())
        detect_request.timeout_s = float(self.get_parameter("perception_timeout_s").value)
        detected = call_service(self._detect, detect_request, detect_request.timeout_s + 2.0)
        timings.append(StageTiming(stage="perception", seconds=time.perf_counter() - started))
        timings += _detail("perception", detected.timings)
        if not detected.success:
            response.success, response.message = False, f"perception: {detected.message}"
            return
        clouds = detected.clouds
        if not clouds.instances:
            response.success, response.message = False, "no objects detected"
            return

        t0 = time.perf_counter()
        fit_request = FitSuperquadrics.Request(
            clouds=clouds,
            method=self.get_parameter("fitting_method").value,
            refit_all=bool(request.refit),
        )
        fitted = call_service(
            self._fit, fit_request, float(self.get_parameter("fitting_timeout_s").value)
        )
        timings.append(StageTiming(stage="fitting", seconds=time.perf_counter() - t0))
        timings += _detail("fitting", fitted.timings)
        if not fitted.success:
            response.success, response.message = False, f"fitting: {fitted.message}"
            return
        response.scene = fitted.superquadrics

        t0 = time.perf_counter()
        T_world_camera = transform_msg_to_matrix(clouds.world_from_camera)
        clouds_world = {}
        for instance in clouds.instances:
            points = pointcloud2_to_xyz(instance.cloud).astype(float)
            points = points[np.all(np.isfinite(points), axis=1)]
            clouds_world[instance.instance_id] = transform_points(T_world_camera, points)
        fits = [
            (
                sq_msg.instance_id,
                msg_to_superquadric(sq_msg),
                clouds_world.get(sq_msg.instance_id, np.zeros((0, 3))),
            )
            for sq_msg in fitted.superquadrics.superquadrics
        ]
        if not fits:
            response.success = False
            response.message = "no object could be fitted: " + "; ".join(
                f"#{s.instance_id}: {s.reason}" for s in fitted.statuses if not s.success
            )
            return
        scene = planning_inputs(
            fits,
            {
                i.instance_id: (len(clouds_world[i.instance_id]), i.mask_area)
                for i in clouds.instances
            },
            T_world_camera[:3, 3],
            float(self.bin_geometry.T_world_bin[2, 3])
            if self.get_parameter("rest_on_support").value
            else None,
            join_parts=bool(self.get_parameter("join_parts").value),
            quality_scale_m=float(self.get_parameter("quality_scale_m").value),
            min_coverage=float(self.get_parameter("min_depth_coverage").value),
        )
        objects, measured, absorbed = scene.objects, scene.targets, scene.absorbed
        planned = {o.instance_id: o.sq for o in objects}
        response.scene.superquadrics = [  # the SQs the grasps were planned on
            m for m in response.scene.superquadrics if m.instance_id not in absorbed
        ]
        for sq_msg in response.scene.superquadrics:
            sq = planned.get(sq_msg.instance_id)
            if sq is not None:
                sq_msg.pose = matrix_to_pose(as_transform(sq.rotation, sq.translation))
                sq_msg.a1, sq_msg.a2, sq_msg.a3 = (float(v) for v in sq.scales)
        requested = absorbed.get(request.target_instance_id, request.target_instance_id)
        wanted = [requested] if requested else measured
        targets = [i for i in wanted if i in measured]
        unsegmented = None
        if self.get_parameter("unsegmented_obstacles").value:
            unsegmented = transform_points(T_world_camera, finite_xyz_or_empty(clouds.unsegmented))
            response.unsegmented = xyz_to_pointcloud2(
                unsegmented, Header(stamp=clouds.header.stamp, frame_id=self.world_frame)
            )
        result = self.planner.plan(
            objects,
            self.T_world_base,
            self.bin_geometry,
            q_seed=self._q_current,
            targets=targets,
            unsegmented=unsegmented,
        )
        timings.append(StageTiming(stage="planning", seconds=time.perf_counter() - t0))
        timings.append(StageTiming(stage="total", seconds=time.perf_counter() - started))
        response.timings = timings
        response.rejections = [KeyValue(key=k, value=str(v)) for k, v in result.rejections.items()]

        header = Header(stamp=clouds.header.stamp, frame_id=self.world_frame)
        ranked = [candidate_to_msg(c, header) for c in result.ranked]
        self._grasp_pub.publish(GraspArray(header=header, grasps=ranked))
        self._marker_pub.publish(
            grasp_markers(
                header, [(c.T_world_tcp, c.opening, i == 0) for i, c in enumerate(result.ranked)]
            )
        )
        if result.best is None:
            reasons = ", ".join(f"{k}={v}" for k, v in result.rejections.items() if v)
            response.success = False
            response.message = (
                f"nothing reachable or collision-free ({reasons or 'no candidates'})"
            )
            return
        response.success = True
        response.grasp = ranked[0]
        response.alternatives = ranked[1 : 1 + int(self.get_parameter("max_alternatives").value)]
        response.message = (
            f"grasp on #{result.best.instance_id} (top-down "
            f"{result.best.top_down:.2f}) from {len(objects)} objects, "
            f"{len(result.ranked)} valid grasps"
        )


def main(args=None) -> None:
    rclpy.init(args=args)
    node = None
    try:
        node = GraspPlannerNode()
        executor = MultiThreadedExecutor(num_threads=4)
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
