"""camera_node as a separate process (`ros2 run`): image folders and videos, looping and once,
calibration in CameraInfo, size mismatches, missing sources, and the sim relay."""

from __future__ import annotations

import itertools
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest

pytest.importorskip("rgbsq_msgs", reason="needs the ROS workspace (make test)")

from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image

from rgbsq.graph import NodeSpec
from rgbsq.graph.processes import wait_until
from rgbsq.rosconv import image_to_numpy, numpy_to_image, stamp_to_seconds
from test.helpers.ros_client import RosTestClient

PARAMS = str(Path(__file__).resolve().parents[2] / "params" / "camera_node.yaml")
IMAGE_TOPIC = "camera/color/image_raw"
INFO_TOPIC = "camera/color/camera_info"
W, H = 64, 48
RED = (10, 90, 170, 250)  # the red channel tells the frames apart
LOOP_RATE_HZ = 5.0
LOOP_TOLERANCE_PERIODS = 1.5


class Collector:
    """Keeps every message of a topic (sensor-data QoS) from creation on."""

    def __init__(self, client: RosTestClient, msg_type, topic: str) -> None:
        self.msgs: list = []
        self._lock = threading.Lock()
        self._node = client.node
        self._sub = client.node.create_subscription(
            msg_type, topic, self._callback, qos_profile_sensor_data
        )

    def _callback(self, msg) -> None:
        with self._lock:
            self.msgs.append(msg)

    def wait(self, n: int, timeout_s: float = 20.0) -> list:
        ok = wait_until(lambda: len(self.msgs) >= n, timeout_s)
        assert ok, f"got {len(self.msgs)} of {n} messages within {timeout_s} s"
        with self._lock:
            return list(self.msgs)

    def close(self) -> None:
        self._node.destroy_subscription(self._sub)


def _frame(i: int, w: int = W, h: int = H) -> np.ndarray:
    """RGB (h, w, 3): red = RED[i], green = 100, blue = 200."""
    rgb = np.empty((h, w, 3), np.uint8)
    rgb[..., 0], rgb[..., 1], rgb[..., 2] = RED[i], 100, 200
    return rgb


@pytest.fixture
def folder(tmp_path) -> Path:
    d = tmp_path / "images"
    d.mkdir()
    for i in range(3):
        cv2.imwrite(str(d / f"frame_{i:02d}.png"), cv2.cvtColor(_frame(i), cv2.COLOR_RGB2BGR))
    (d / "notes.txt").write_text("not an image")
    return d


@pytest.fixture
def video(tmp_path) -> Path:
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (W, H))
    assert writer.isOpened()
    for i in range(4):
        writer.write(cv2.cvtColor(_frame(i), cv2.COLOR_RGB2BGR))
    writer.release()
    return path


@pytest.fixture
def client(ros_context):
    c = RosTestClient(ros_context)
    yield c
    c.close()


def _source(kind: str, location, **extra) -> dict:
    params = {"source": kind, "location": str(location), "width": W, "height": H}
    params.update({"cx": (W - 1) / 2, "cy": (H - 1) / 2, "rate_hz": 20.0})
    params.update(extra)
    return params


def _red(msg: Image) -> int:
    return int(np.median(image_to_numpy(msg, ("rgb8",))[..., 0]))


def _index(red: int, tol: int) -> int:
    matches = [i for i, r in enumerate(RED) if abs(r - red) <= tol]
    assert len(matches) == 1, f"red {red} matches no frame"
    return matches[0]


def _assert_loops_in_order(msgs: list, order: list[int], n_frames: int, rate_hz: float) -> None:
    """Each received frame follows the one before in name order, looping after ``n_frames``.

    Sensor-data QoS is best effort, so a message may be lost on the way (seen in CI: two
    frames lost during discovery), and the timer's callbacks run late when the machine is
    busy (seen in a fresh-clone CI run: two frames less than 0.1 s apart at 5 Hz).
    Each step of the frame index (a lost message makes it larger) is taken as the number of
    frames published between two received ones, adding whole loops where the stamps say so;
    every step must be at least 1 (no frame repeated), and the steps summed from the first
    message must match the time since it within ``LOOP_TOLERANCE_PERIODS`` (jitter, or a
    missed timer tick); frames out of order drift by more.
    """
    stamps = np.array([stamp_to_seconds(m.header.stamp) for m in msgs])
    gaps = np.diff(stamps) * rate_hz  # in periods
    steps = []
    for (i, j), gap in zip(itertools.pairwise(order), gaps, strict=True):
        step = (j - i) % n_frames
        steps.append(step + n_frames * max(0, round((gap - step) / n_frames)))
    assert all(k >= 1 for k in steps), f"a frame was repeated: {order}, {gaps.round(2)}"
    drift = np.abs(np.cumsum(steps) - np.cumsum(gaps))
    assert np.all(drift < LOOP_TOLERANCE_PERIODS), (order, steps, gaps.round(2).tolist())


def test_folder_loops_with_calibration_and_stops_cleanly(node_graph, client, folder):
    images = Collector(client, Image, IMAGE_TOPIC)
    infos = Collector(client, CameraInfo, INFO_TOPIC)
    d = [0.1, -0.05, 0.001, 0.002, 0.01]
    node = node_graph.start(
        NodeSpec(
            "rgbsq_perception",
            "camera_node",
            PARAMS,
            _source(
                "folder",
                folder,
                fx=80.0,
                fy=81.0,
                d=d,
                frame_id="test_optical_frame",
                rate_hz=LOOP_RATE_HZ,
            ),
        )
    )
    msgs = images.wait(8)
    info = infos.wait(1)[-1]
    for m in msgs:
        assert (m.encoding, m.width, m.height, m.step) == ("rgb8", W, H, 3 * W)
        assert m.header.frame_id == "test_optical_frame"
        np.testing.assert_array_equal(image_to_numpy(m)[0, 0], [_red(m), 100, 200])
    _assert_loops_in_order(msgs, [_index(_red(m), 0) for m in msgs], 3, LOOP_RATE_HZ)

    assert info.header.frame_id == "test_optical_frame"
    assert (info.width, info.height, info.distortion_model) == (W, H, "plumb_bob")
    np.testing.assert_allclose(info.d, d)
    np.testing.assert_allclose(info.k, [80.0, 0, (W - 1) / 2, 0, 81.0, (H - 1) / 2, 0, 0, 1])
    np.testing.assert_allclose(info.p[:3], info.k[:3])
    image_stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in msgs}
    assert (info.header.stamp.sec, info.header.stamp.nanosec) in image_stamps
    assert node.alive
    assert node_graph.stop()["camera_node"] == 0  # SIGINT: clean exit


def test_video_loops(node_graph, client, video):
    images = Collector(client, Image, IMAGE_TOPIC)
    source = _source("video", video, rate_hz=LOOP_RATE_HZ)
    node_graph.start(NodeSpec("rgbsq_perception", "camera_node", None, source))
    msgs = images.wait(7)
    assert all((m.encoding, m.width, m.height) == ("rgb8", W, H) for m in msgs)
    order = [_index(_red(m), 12) for m in msgs]  # MJPG is lossy
    _assert_loops_in_order(msgs, order, 4, LOOP_RATE_HZ)


def test_once_sources_stop(node_graph, client, folder, video):
    exiting = node_graph.start(
        NodeSpec(
            "rgbsq_perception",
            "camera_node",
            None,
            _source("folder", folder, loop=False, on_exhausted="exit"),
            name="cam_folder_once",
        )
    )
    staying = node_graph.start(
        NodeSpec(
            "rgbsq_perception",
            "camera_node",
            None,
            _source("video", video, loop=False),
            name="cam_video_once",
        )
    )
    assert wait_until(lambda: not exiting.alive, 30.0), exiting.log_tail()
    assert exiting.process.returncode == 0, exiting.log_tail()
    assert "exhausted after 3 frames" in exiting.log_tail()
    assert wait_until(lambda: "exhausted after 4 frames" in staying.log_tail(), 30.0)
    assert "still running" in staying.log_tail()
    images = Collector(client, Image, IMAGE_TOPIC)
    assert not wait_until(lambda: len(images.msgs) > 0, 1.5), "a once-source kept publishing"
    assert staying.alive


def test_missing_sources_exit_with_a_message(node_graph, tmp_path):
    cases = {
        "cam_no_folder": (_source("folder", tmp_path / "nope"), "does not exist"),
        "cam_no_video": (_source("video", tmp_path / "nope.avi"), "does not exist"),
        "cam_no_device": (_source("device", "/dev/video97"), "cannot open camera device"),
        "cam_no_location": (_source("folder", ""), "needs location"),
        "cam_bad_rate": (_source("folder", tmp_path, rate_hz=500.0), "out of range"),
    }
    nodes = {
        name: node_graph.start(NodeSpec("rgbsq_perception", "camera_node", None, p, name=name))
        for name, (p, _) in cases.items()
    }
    for name, node in nodes.items():
        assert wait_until(lambda n=node: not n.alive, 30.0), f"{name} still running"
        log = node.log_tail()
        assert node.process.returncode == 1, log
        assert "cannot start" in log and cases[name][1] in log, log
        assert "Traceback" not in log, log


def test_size_mismatch_error_or_resize(node_graph, client, folder):
    images = Collector(client, Image, IMAGE_TOPIC)
    infos = Collector(client, CameraInfo, INFO_TOPIC)
    strict = node_graph.start(
        NodeSpec(
            "rgbsq_perception",
            "camera_node",
            None,
            _source("folder", folder, width=W + 2),
            name="cam_strict",
        )
    )
    node_graph.start(
        NodeSpec(
            "rgbsq_perception",
            "camera_node",
            None,
            _source("folder", folder, width=W // 2, height=H // 2, size_mismatch="resize"),
            name="cam_resize",
        )
    )
    msgs = images.wait(3)
    assert all((m.width, m.height) == (W // 2, H // 2) for m in msgs), "only resized frames"
    assert all((i.width, i.height) == (W // 2, H // 2) for i in infos.wait(1))
    np.testing.assert_array_equal(image_to_numpy(msgs[0])[5, 5, 1:], [100, 200])
    expected = f"frame is {W}x{H} px but the calibration is for {W + 2}x{H} px"
    assert wait_until(lambda: expected in strict.log_tail(), 10.0), strict.log_tail()
    assert strict.alive


def test_sim_relay_keeps_stamps_and_never_repeats(node_graph, client):
    images = Collector(client, Image, IMAGE_TOPIC)
    infos = Collector(client, CameraInfo, INFO_TOPIC)
    node_graph.start(
        NodeSpec(
            "rgbsq_perception",
            "camera_node",
            PARAMS,
            {"source": "sim", "rate_hz": 20.0, "frame_id": "relay_frame"},
        )
    )
    qos = qos_profile_sensor_data
    image_pub = client.node.create_publisher(Image, "sim_camera/color/image_raw", qos)
    info_pub = client.node.create_publisher(CameraInfo, "sim_camera/color/camera_info", qos)
    published = 0

    def publish() -> None:
        nonlocal published
        now = client.node.get_clock().now().to_msg()
        image = numpy_to_image(_frame(published % 4), "rgb8")
        image.header.stamp, image.header.frame_id = now, "sim_frame"
        info = CameraInfo(width=W, height=H, distortion_model="plumb_bob")
        info.header = image.header
        info.k = [50.0, 0.0, 31.5, 0.0, 50.0, 23.5, 0.0, 0.0, 1.0]
        info_pub.publish(info)
        image_pub.publish(image)
        published += 1

    timer = client.node.create_timer(0.2, publish)  # 5 Hz into a 20 Hz relay
    try:
        msgs = images.wait(5, timeout_s=30.0)
    finally:
        client.node.destroy_timer(timer)
    assert len(images.msgs) <= published
    stamps = [stamp_to_seconds(m.header.stamp) for m in msgs]
    assert np.all(np.diff(stamps) > 0), "a frame was repeated"
    assert all(m.header.frame_id == "relay_frame" and m.encoding == "rgb8" for m in msgs)
    np.testing.assert_array_equal(image_to_numpy(msgs[0])[0, 0, 1:], [100, 200])
    info = infos.wait(1)[-1]
    assert info.header.frame_id == "relay_frame" and info.k[0] == 50.0
