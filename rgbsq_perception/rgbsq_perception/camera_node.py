"""camera_node: RGB images and their calibration from a camera, a video, a folder or the sim.

Publishes   camera/color/image_raw (sensor_msgs/Image, rgb8)
            camera/color/camera_info (sensor_msgs/CameraInfo)          (both sensor-data QoS)
Subscribes  sim_camera/color/image_raw, sim_camera/color/camera_info   (source:=sim only)

Sources (parameter ``source``):
  device  an OpenCV capture device: ``location`` is an index ("0") or a path (/dev/video2)
  video   a video file (``location``), looping or once (``loop``)
  folder  the images of a folder in name order (``location``), looping or once
  sim     relays the simulator's camera: start pybullet_bridge with its camera topics remapped,
          ``-r camera/color/image_raw:=sim_camera/color/image_raw
          -r camera/color/camera_info:=sim_camera/color/camera_info``; each new sim frame is
          republished once (at most ``rate_hz``) with the sim's stamp and intrinsics, and the
          frame id set to ``frame_id``. The calibration parameters are not used.

Every frame is stamped with its acquisition time and carries ``frame_id``. Device: the time the
frame left the driver less ``device_latency_s`` (the device is read continuously, so no old
frame from the driver's queue is published); video, folder: when it was read; sim: the
render's stamp. A frame whose size differs from the calibration is dropped with an error
(``size_mismatch:=error``) or resized to it (``size_mismatch:=resize``).
A missing device, file or folder is reported at start and the node exits with code 1. When a
``loop:=false`` source ends the node logs it and keeps running (``on_exhausted:=keep_running``)
or exits with code 0 (``on_exhausted:=exit``).
"""

from __future__ import annotations

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.task import Future
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header

from rgbsq.errors import ConfigError, RgbsqError
from rgbsq.perception.camera_stream import (
    DISTORTION_MODELS,
    SIZE_POLICIES,
    CameraCalibration,
    CameraStream,
    FrameSizeError,
    fit_to_size,
)
from rgbsq.perception.errors import PerceptionInputError
from rgbsq.perception.images import COLOR_ENCODINGS, decode_color
from rgbsq.perception.sources import OpenCVDeviceSource, open_frame_source
from rgbsq.rosconv import numpy_to_image

SOURCES = ("device", "video", "folder", "sim")
EXHAUSTED_ACTIONS = ("keep_running", "exit")
SIM_IMAGE_TOPIC = "sim_camera/color/image_raw"
SIM_INFO_TOPIC = "sim_camera/color/camera_info"


def _float(description: str, low: float, high: float) -> ParameterDescriptor:
    return ParameterDescriptor(
        description=description,
        read_only=True,
        floating_point_range=[FloatingPointRange(from_value=low, to_value=high, step=0.0)],
    )


def _int(description: str, low: int, high: int) -> ParameterDescriptor:
    return ParameterDescriptor(
        description=description,
        read_only=True,
        integer_range=[IntegerRange(from_value=low, to_value=high, step=1)],
    )


def _choice(description: str, allowed: tuple[str, ...]) -> ParameterDescriptor:
    return ParameterDescriptor(
        description=description,
        read_only=True,
        additional_constraints=f"one of: {', '.join(allowed)}",
    )


def _check_choice(name: str, value: str, allowed) -> str:
    if value not in allowed:
        raise ConfigError(f"parameter {name}={value!r} is not allowed; use one of {list(allowed)}")
    return value


def camera_info_msg(calibration: CameraCalibration, frame_id: str) -> CameraInfo:
    """CameraInfo of ``calibration`` (raw images: R = I, P = [K | 0]); stamp left unset."""
    cam = calibration.intrinsics
    info = CameraInfo(
        header=Header(frame_id=frame_id),
        width=cam.width,
        height=cam.height,
        distortion_model=calibration.distortion_model,
    )
    info.d = list(calibration.distortion)
    info.k = [float(v) for v in cam.K.reshape(-1)]
    info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    info.p = [float(v) for v in calibration.P.reshape(-1)]
    return info


class CameraNode(Node):
    """Thin ROS layer over :class:`rgbsq.perception.camera_stream.CameraStream`."""

    def __init__(self, **kwargs) -> None:
        super().__init__("camera_node", **kwargs)
        self.declare_parameter(
            "source",
            "sim",
            _choice("where frames come from: device | video | folder | sim", SOURCES),
        )
        self.declare_parameter(
            "location",
            "",
            ParameterDescriptor(
                description="device index or path, video file, or image folder (not for sim)",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "loop",
            True,
            ParameterDescriptor(
                description="video/folder: start again at the end (false: play once)",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "on_exhausted",
            "keep_running",
            _choice("when a once-source ends: keep_running | exit (code 0)", EXHAUSTED_ACTIONS),
        )
        self.declare_parameter("rate_hz", 5.0, _float("frames published per second", 0.1, 120.0))
        self.declare_parameter(
            "device_latency_s",
            0.05,
            _float(
                "device: time from exposure to the frame leaving the capture driver, taken off "
                "its stamp [s] (measure yours, e.g. by filming a running clock)",
                0.0,
                1.0,
            ),
        )
        self.declare_parameter("width", 640, _int("calibrated image width [px]", 1, 16384))
        self.declare_parameter("height", 480, _int("calibrated image height [px]", 1, 16384))
        self.declare_parameter("fx", 600.0, _float("focal length x [px]", 1e-3, 1e6))
        self.declare_parameter("fy", 600.0, _float("focal length y [px]", 1e-3, 1e6))
        self.declare_parameter("cx", 319.5, _float("principal point x [px]", -1e5, 1e5))
        self.declare_parameter("cy", 239.5, _float("principal point y [px]", -1e5, 1e5))
        self.declare_parameter(
            "distortion_model",
            "plumb_bob",
            _choice("CameraInfo distortion model", tuple(DISTORTION_MODELS)),
        )
        self.declare_parameter(
            "d",
            [0.0] * 5,
            ParameterDescriptor(
                type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                description="distortion coefficients (plumb_bob: k1, k2, t1, t2, k3)",
                read_only=True,
            ),
        )
        self.declare_parameter(
            "frame_id",
            "camera_color_optical_frame",
            ParameterDescriptor(description="optical frame id of images and info", read_only=True),
        )
        self.declare_parameter(
            "size_mismatch",
            "error",
            _choice("a frame of another size: error (dropped) | resize", SIZE_POLICIES),
        )
        self.done = Future()  # set when the node should exit (on_exhausted:=exit)
        self.stream: CameraStream | None = None
        self._device = False
        self._timer = None

    def p(self, name: str):
        return self.get_parameter(name).value

    def start(self) -> None:
        """Open the source and start publishing; raises RgbsqError when it cannot."""
        source = _check_choice("source", self.p("source"), SOURCES)
        _check_choice("on_exhausted", self.p("on_exhausted"), EXHAUSTED_ACTIONS)
        self.size_policy = _check_choice("size_mismatch", self.p("size_mismatch"), SIZE_POLICIES)
        self.frame_id = self.p("frame_id")
        self.calibration = CameraCalibration.from_values(
            self.p("fx"),
            self.p("fy"),
            self.p("cx"),
            self.p("cy"),
            self.p("width"),
            self.p("height"),
            tuple(self.p("d")),
            _check_choice("distortion_model", self.p("distortion_model"), DISTORTION_MODELS),
        )
        self._info = camera_info_msg(self.calibration, self.frame_id)
        qos = qos_profile_sensor_data
        self._image_pub = self.create_publisher(Image, "camera/color/image_raw", qos)
        self._info_pub = self.create_publisher(CameraInfo, "camera/color/camera_info", qos)
        period = 1.0 / self.p("rate_hz")
        if source == "sim":
            self._start_sim(qos)
            self._timer = self.create_timer(period, self._relay_sim)
            return
        location = self.p("location")
        if not location:
            raise ConfigError(f"source:={source} needs location:=<device, file or folder>")
        cam = self.calibration.intrinsics
        self._device = source == "device"
        if self._device:
            device = int(location) if location.isdigit() else location
            frames = OpenCVDeviceSource(device, cam.width, cam.height)
        else:
            frames = open_frame_source(source, location, self.p("loop"))
        self.stream = CameraStream(
            frames, cam.width, cam.height, self.size_policy, finite=source != "device"
        )
        mode = "" if source == "device" else (" looping" if self.p("loop") else " once")
        self.get_logger().info(
            f"publishing {source} {location!r}{mode} at {self.p('rate_hz'):g} Hz as "
            f"{cam.width}x{cam.height} rgb8 in {self.frame_id}"
        )
        self._timer = self.create_timer(period, self._publish_next)

    # -- device / video / folder ---------------------------------------------------------------
    def _publish_next(self) -> None:
        try:
            rgb = self.stream.read()
        except FrameSizeError as error:
            self.get_logger().error(f"frame dropped: {error}", throttle_duration_sec=5.0)
            return
        except RgbsqError as error:  # e.g. an undecodable file in the folder
            self.get_logger().error(f"frame skipped: {error}", throttle_duration_sec=5.0)
            return
        # acquisition: a device frame left the driver frame_age_s() ago, plus the device's
        # latency before that; video and folder frames are made as they are read
        age = self.stream.frame_age_s()
        if self._device:
            age += self.p("device_latency_s")
        stamp = (self.get_clock().now() - Duration(nanoseconds=int(age * 1e9))).to_msg()
        if rgb is None:
            if self.stream.exhausted:
                self._exhausted()
            else:
                self.get_logger().warn("camera device gave no frame", throttle_duration_sec=5.0)
            return
        header = Header(stamp=stamp, frame_id=self.frame_id)
        self._info.header = header
        self._image_pub.publish(numpy_to_image(rgb, "rgb8", header))
        self._info_pub.publish(self._info)

    def _exhausted(self) -> None:
        self._timer.cancel()
        exit_now = self.p("on_exhausted") == "exit"
        self.get_logger().info(
            f"source {self.p('location')!r} exhausted after {self.stream.frames_read} frames "
            f"(loop:=false); {'exiting' if exit_now else 'no more images, still running'}"
        )
        if exit_now and not self.done.done():
            self.done.set_result(True)

    # -- sim relay -----------------------------------------------------------------------------
    def _start_sim(self, qos) -> None:
        self._sim_image: Image | None = None
        self._sim_info: CameraInfo | None = None
        self._sim_fresh = False
        self._waiting_ticks = 0
        self.create_subscription(Image, SIM_IMAGE_TOPIC, self._on_sim_image, qos)
        self.create_subscription(CameraInfo, SIM_INFO_TOPIC, self._on_sim_info, qos)
        self.get_logger().info(
            f"relaying {self.resolve_topic_name(SIM_IMAGE_TOPIC)} (+ camera_info) at up to "
            f"{self.p('rate_hz'):g} Hz in {self.frame_id}"
        )

    def _on_sim_image(self, msg: Image) -> None:
        self._sim_image, self._sim_fresh = msg, True

    def _on_sim_info(self, msg: CameraInfo) -> None:
        self._sim_info = msg

    def _relay_sim(self) -> None:
        if not self._sim_fresh or self._sim_info is None:
            self._waiting_ticks += 1
            if self._waiting_ticks * self._timer.timer_period_ns > 5e9:
                self.get_logger().warn(
                    f"no image and camera_info on {self.resolve_topic_name(SIM_IMAGE_TOPIC)} "
                    f"yet; is pybullet_bridge running with its camera topics remapped?",
                    throttle_duration_sec=10.0,
                )
            return
        self._waiting_ticks = 0
        msg, info, self._sim_fresh = self._sim_image, self._sim_info, False
        try:
            image = self._sim_to_rgb8(msg, info)
        except RgbsqError as error:
            self.get_logger().error(f"sim frame dropped: {error}", throttle_duration_sec=5.0)
            return
        header = Header(stamp=msg.header.stamp, frame_id=self.frame_id)
        image.header = header
        info.header = header
        self._image_pub.publish(image)
        self._info_pub.publish(info)

    def _sim_to_rgb8(self, msg: Image, info: CameraInfo) -> Image:
        """The sim image as rgb8 at the size of the sim's camera_info."""
        if msg.encoding == "rgb8" and (msg.width, msg.height) == (info.width, info.height):
            return msg
        if msg.encoding not in COLOR_ENCODINGS:
            raise PerceptionInputError(
                f"sim image encoding {msg.encoding!r}; allowed: {', '.join(COLOR_ENCODINGS)}"
            )
        rgb = decode_color(msg.data, msg.encoding, msg.width, msg.height, msg.step)
        rgb = fit_to_size(rgb, info.width, info.height, self.size_policy)
        return numpy_to_image(rgb, "rgb8")

    def destroy_node(self) -> None:
        if self.stream is not None:
            self.stream.close()
        super().destroy_node()


def main(args=None) -> int:
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = CameraNode()
        node.start()
        rclpy.spin_until_future_complete(node, node.done)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (RgbsqError, ParameterException) as error:  # missing device/file, bad parameters
        rclpy.logging.get_logger("camera_node").fatal(f"cannot start: {error}")
        code = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    raise SystemExit(main())
