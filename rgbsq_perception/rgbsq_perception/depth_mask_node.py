"""depth_mask_node: one RGB image (+ CameraInfo, + optional aligned depth) -> instance clouds.

Subscribes  camera/color/image_raw (rgb8/bgr8/...), camera/color/camera_info,
            camera/depth/image_raw (32FC1 [m] or 16UC1 [mm]; depth_backend = sensor),
            sim/ground_truth/instance_mask (32SC1; mask_backend = ground_truth, ablations only)
            (all sensor-data QoS)
Publishes   instance_clouds (rgbsq_msgs/InstanceCloudArray: one PointCloud2 per object in the
            camera frame, with the camera pose in the world frame and the bin content in no
            instance), unsegmented_cloud (PointCloud2: that content alone, for RViz),
            instance_mask (32SC1), perception/overlay (rgb8 debug picture)
Serves      detect_instances (rgbsq_msgs/srv/DetectInstances): processes the first frame stamped
            at or after the request's not_before.

Backends by parameter: depth = sensor | depth_anything | depth_pro (local weights only);
masks = geometric | sam2 | ground_truth. Bad images get a diagnostic; the node keeps running.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np
import rclpy
from geometry_msgs.msg import TransformStamped
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.time import Time
from sensor_msgs.msg import CameraInfo, Image, PointCloud2
from std_msgs.msg import Header

from rgbsq.geometry import quat_xyzw_from_matrix
from rgbsq.perception.bin_geometry import BinGeometry
from rgbsq.perception.camera import CameraIntrinsics
from rgbsq.perception.depth import DEPTH_BACKENDS
from rgbsq.perception.masks import MASK_BACKENDS
from rgbsq.perception.pipeline import DEPTH_ALIGNMENTS, PerceptionPipeline
from rgbsq.rosconv import image_to_numpy, numpy_to_image, xyz_to_pointcloud2
from rgbsq.sim.config import CellConfig
from rgbsq_msgs.msg import InstanceCloud, InstanceCloudArray, StageTiming
from rgbsq_msgs.srv import DetectInstances

COLOR_ENCODINGS = ("rgb8", "bgr8", "mono8")
DEPTH_ENCODINGS = ("32FC1", "16UC1")


def _range(low: float, high: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=low, to_value=high, step=0.0)]


@dataclass
class _Frame:
    """The latest image of each stream; messages are kept, decoded only when processed."""

    rgb: Image | None = None
    info: CameraInfo | None = None
    depth: Image | None = None
    gt: Image | None = None


def _stamp_ns(header: Header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


class DepthMaskNode(Node):
    """Thin ROS wrapper around :class:`rgbsq.perception.pipeline.PerceptionPipeline`."""

    def __init__(self, **kwargs) -> None:
        super().__init__("depth_mask_node", **kwargs)
        d = ParameterDescriptor
        self.declare_parameter(
            "depth_backend",
            "sensor",
            d(description="sensor | depth_anything | depth_pro", read_only=True),
        )
        self.declare_parameter(
            "mask_backend",
            "geometric",
            d(description="geometric | sam2 | ground_truth (ablations only)", read_only=True),
        )
        self.declare_parameter(
            "depth_alignment",
            "auto",
            d(
                description=(
                    "auto | bin | none: fit the depth to the bin's floor, walls, rim and the "
                    "table around it (monocular depth); auto = bin for the model backends, "
                    "none for sensor"
                ),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "depth_weights_dir",
            "",
            d(
                description="local folder of the Depth Pro / Depth Anything V2 weights",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "sam2_weights_dir",
            "",
            d(description="local folder of the SAM 2 weights", read_only=True),
        )
        self.declare_parameter(
            "sam2_image",
            "depth",
            d(
                description="what SAM 2 segments: depth (rendered as an image, the paper) | rgb",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "device", "cpu", d(description="torch device of the models", read_only=True)
        )
        self.declare_parameter(
            "cell_config",
            "",
            d(
                description="YAML of the cell (camera pose, source bin); '' = the defaults",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "world_frame", "world", d(description="world frame id", read_only=True)
        )
        self.declare_parameter(
            "min_points",
            50,
            d(
                description="instances with fewer valid points get no cloud",
                integer_range=[IntegerRange(from_value=1, to_value=100000, step=1)],
            ),
        )
        self.declare_parameter(
            "sync_tolerance_s",
            0.02,
            d(
                description="max stamp difference between colour, depth and ground-truth images",
                floating_point_range=_range(0.0, 1.0),
            ),
        )
        self.declare_parameter(
            "default_timeout_s",
            10.0,
            d(
                description="detect_instances wait for a fresh image when the request gives 0 [s]",
                floating_point_range=_range(0.1, 600.0),
            ),
        )
        self.declare_parameter(
            "stream",
            False,
            d(description="also process every incoming frame (costs CPU); otherwise on request"),
        )
        self.declare_parameter("publish_overlay", True, d(description="publish the overlay"))

        p = self.get_parameter
        cell_path = p("cell_config").value
        cell = CellConfig.from_yaml(cell_path) if cell_path else CellConfig()
        self.T_world_camera = np.asarray(cell.camera.T_world_camera, dtype=float)
        self.world_frame = p("world_frame").value
        depth_name, mask_name = p("depth_backend").value, p("mask_backend").value
        if depth_name not in DEPTH_BACKENDS or mask_name not in MASK_BACKENDS:
            raise ValueError(
                f"depth_backend in {DEPTH_BACKENDS}, mask_backend in "
                f"{MASK_BACKENDS}; got {depth_name!r}, {mask_name!r}"
            )
        alignment = p("depth_alignment").value
        if alignment not in ("auto", *DEPTH_ALIGNMENTS):
            raise ValueError(
                f"depth_alignment must be one of {('auto', *DEPTH_ALIGNMENTS)}, got {alignment!r}"
            )
        if alignment == "auto":
            alignment = "none" if depth_name == "sensor" else "bin"
        depth_kwargs = {}
        if depth_name != "sensor":
            depth_kwargs = {
                "weights_dir": p("depth_weights_dir").value,
                "device": p("device").value,
            }
        mask_kwargs = {}
        if mask_name == "sam2":
            from rgbsq.perception.masks_sam2 import Sam2MaskConfig

            mask_kwargs = {
                "weights_dir": p("sam2_weights_dir").value,
                "device": p("device").value,
                "cfg": Sam2MaskConfig(image=p("sam2_image").value),
            }
        self.pipeline = PerceptionPipeline.from_names(
            depth_name,
            mask_name,
            depth_kwargs,
            mask_kwargs,
            bin_geometry=BinGeometry(cell.source_bin.T_world_bin, cell.source_bin.inner_size),
            min_points=p("min_points").value,
            overlay=p("publish_overlay").value,
            depth_alignment=alignment,
        )
        self.needs_depth = depth_name == "sensor"
        self.needs_gt = mask_name == "ground_truth"

        self._frame = _Frame()
        self._frame_lock = threading.Lock()
        self._new_frame = threading.Condition(self._frame_lock)
        self._work_lock = threading.Lock()
        self._last_error = ""
        sensors = ReentrantCallbackGroup()
        qos = qos_profile_sensor_data
        self.create_subscription(
            Image,
            "camera/color/image_raw",
            lambda m: self._store("rgb", m),
            qos,
            callback_group=sensors,
        )
        self.create_subscription(
            CameraInfo,
            "camera/color/camera_info",
            lambda m: self._store("info", m),
            qos,
            callback_group=sensors,
        )
        if self.needs_depth:
            self.create_subscription(
                Image,
                "camera/depth/image_raw",
                lambda m: self._store("depth", m),
                qos,
                callback_group=sensors,
            )
        if self.needs_gt:
            self.create_subscription(
                Image,
                "sim/ground_truth/instance_mask",
                lambda m: self._store("gt", m),
                qos,
                callback_group=sensors,
            )
        self._cloud_pub = self.create_publisher(InstanceCloudArray, "instance_clouds", 2)
        self._unsegmented_pub = self.create_publisher(PointCloud2, "unsegmented_cloud", 2)
        self._mask_pub = self.create_publisher(Image, "instance_mask", qos)
        self._overlay_pub = self.create_publisher(Image, "perception/overlay", qos)
        self.create_service(
            DetectInstances,
            "detect_instances",
            self._on_detect,
            callback_group=MutuallyExclusiveCallbackGroup(),
        )
        if p("stream").value:
            self.create_timer(
                0.05, self._stream_once, callback_group=MutuallyExclusiveCallbackGroup()
            )
        self._streamed_ns = -1
        self.get_logger().info(f"ready (depth={depth_name}, masks={mask_name})")

    # -- input ---------------------------------------------------------------------------------
    def _store(self, kind: str, msg) -> None:
        with self._new_frame:
            setattr(self._frame, kind, msg)
            self._new_frame.notify_all()

    def _complete_frame(self, not_before_ns: int) -> _Frame | None:
        """A consistent set of the latest messages stamped at/after not_before, or None."""
        frame = self._frame
        if frame.rgb is None or frame.info is None:
            return None
        stamp = _stamp_ns(frame.rgb.header)
        if stamp < not_before_ns:
            return None
        tolerance = int(1e9 * self.get_parameter("sync_tolerance_s").value)
        for needed, msg in ((self.needs_depth, frame.depth), (self.needs_gt, frame.gt)):
            if needed and (msg is None or abs(_stamp_ns(msg.header) - stamp) > tolerance):
                return None
        return _Frame(frame.rgb, frame.info, frame.depth, frame.gt)

    def _wait_for_frame(self, not_before_ns: int, timeout_s: float) -> _Frame | None:
        deadline = time.monotonic() + timeout_s
        with self._new_frame:
            while True:
                frame = self._complete_frame(not_before_ns)
                remaining = deadline - time.monotonic()
                if frame is not None or remaining <= 0:
                    return frame
                self._new_frame.wait(timeout=min(remaining, 0.2))

    # -- processing ----------------------------------------------------------------------------
    def _process(self, frame: _Frame) -> tuple[InstanceCloudArray, list[StageTiming]]:
        """Decode, validate, run the pipeline and publish; raises ValueError on bad input."""
        rgb_msg, info = frame.rgb, frame.info
        if (info.width, info.height) != (rgb_msg.width, rgb_msg.height):
            raise ValueError(
                f"image is {rgb_msg.width}x{rgb_msg.height} but CameraInfo says "
                f"{info.width}x{info.height}"
            )
        if rgb_msg.header.frame_id != info.header.frame_id:
            raise ValueError(
                f"image frame {rgb_msg.header.frame_id!r} != CameraInfo frame "
                f"{info.header.frame_id!r}"
            )
        rgb = image_to_numpy(rgb_msg, expected=COLOR_ENCODINGS)
        if rgb_msg.encoding == "bgr8":
            rgb = rgb[..., ::-1]
        elif rgb_msg.encoding == "mono8":
            rgb = np.repeat(rgb[..., None], 3, axis=2)
        intrinsics = CameraIntrinsics.from_camera_info(info.k, info.width, info.height)
        depth = None
        if self.needs_depth:
            depth = image_to_numpy(frame.depth, expected=DEPTH_ENCODINGS)
            depth = (
                depth.astype(np.float32) * 1e-3
                if frame.depth.encoding == "16UC1"
                else depth.astype(np.float32)
            )
            depth = np.where(depth > 0, depth, np.nan).astype(np.float32)
            if depth.shape != rgb.shape[:2]:
                raise ValueError(f"depth {depth.shape} is not aligned with colour {rgb.shape[:2]}")
        gt = image_to_numpy(frame.gt, expected=("32SC1",)) if self.needs_gt else None
        result = self.pipeline.process(
            np.ascontiguousarray(rgb),
            intrinsics,
            self.T_world_camera,
            depth,
            gt,
            rgb_msg.header.stamp,
        )
        if result.alignment_warning:
            self.get_logger().warning(result.alignment_warning, throttle_duration_sec=10.0)
        t0 = time.perf_counter()
        header = rgb_msg.header
        clouds = InstanceCloudArray(header=header)
        for cloud in result.clouds:
            clouds.instances.append(
                InstanceCloud(
                    instance_id=int(cloud.instance_id),
                    mask_area=int(cloud.mask_area),
                    source_image_stamp=header.stamp,
                    cloud=xyz_to_pointcloud2(cloud.points_camera, header),
                )
            )
        clouds.unsegmented = xyz_to_pointcloud2(result.unsegmented_camera, header)
        clouds.world_from_camera = self._world_from_camera(header)
        self._cloud_pub.publish(clouds)
        self._unsegmented_pub.publish(clouds.unsegmented)
        self._mask_pub.publish(
            numpy_to_image(result.instance_mask.astype(np.int32), "32SC1", header)
        )
        if result.overlay.size:
            self._overlay_pub.publish(numpy_to_image(result.overlay, "rgb8", header))
        timings = [StageTiming(stage=k, seconds=float(v)) for k, v in result.timings_s.items()]
        timings.append(StageTiming(stage="publish", seconds=time.perf_counter() - t0))
        return clouds, timings

    def _world_from_camera(self, header: Header) -> TransformStamped:
        tf = TransformStamped()
        tf.header.stamp, tf.header.frame_id = header.stamp, self.world_frame
        tf.child_frame_id = header.frame_id
        t, q = self.T_world_camera[:3, 3], quat_xyzw_from_matrix(self.T_world_camera[:3, :3])
        tf.transform.translation.x, tf.transform.translation.y, tf.transform.translation.z = (
            float(v) for v in t
        )
        r = tf.transform.rotation
        r.x, r.y, r.z, r.w = (float(v) for v in q)
        return tf

    # -- service and streaming -----------------------------------------------------------------
    def _on_detect(self, request, response):
        timeout = request.timeout_s or self.get_parameter("default_timeout_s").value
        if not np.isfinite(timeout) or timeout <= 0:
            response.success, response.message = False, f"bad timeout_s {request.timeout_s}"
            return response
        not_before = Time.from_msg(request.not_before).nanoseconds
        started = time.perf_counter()
        frame = self._wait_for_frame(not_before, float(timeout))
        waited = time.perf_counter() - started
        if frame is None:
            streams = (
                "colour + camera_info"
                + (" + depth" if self.needs_depth else "")
                + (" + ground truth" if self.needs_gt else "")
            )
            response.success = False
            response.message = (
                f"no {streams} stamped after the request within {timeout:.1f} s "
                "(is the camera publishing?)"
            )
            return response
        with self._work_lock:
            try:
                clouds, timings = self._process(frame)
            except Exception as error:  # bad image: diagnose, keep running
                response.success, response.message = False, f"bad input: {error}"
                self.get_logger().error(response.message, throttle_duration_sec=2.0)
                return response
        response.success = True
        response.clouds = clouds
        response.timings = [StageTiming(stage="wait_for_image", seconds=waited), *timings]
        response.message = f"{len(clouds.instances)} instances"
        return response

    def _stream_once(self) -> None:
        with self._frame_lock:
            frame = self._complete_frame(self._streamed_ns + 1)
        if frame is None or not self._work_lock.acquire(blocking=False):
            return
        try:
            self._streamed_ns = _stamp_ns(frame.rgb.header)
            self._process(frame)
        except Exception as error:
            self.get_logger().error(f"bad input: {error}", throttle_duration_sec=2.0)
        finally:
            self._work_lock.release()


def main(args=None) -> None:
    rclpy.init(args=args)
    node = None
    try:
        node = DepthMaskNode()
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
