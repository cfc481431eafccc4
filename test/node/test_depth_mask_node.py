"""depth_mask_node as a `ros2 run` process: instance clouds from a rendered cell frame through
detect_instances and the topics; bad images get a diagnostic and the node keeps running."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rgbsq_msgs", reason="needs the ROS workspace (make test)")

from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header

from rgbsq.geometry import transform_points
from rgbsq.graph import NodeSpec
from rgbsq.perception.sim_frames import cell_frames
from rgbsq.rosconv import numpy_to_image, pointcloud2_to_xyz, transform_msg_to_matrix
from rgbsq_msgs.srv import DetectInstances
from test.helpers.ros_client import RosTestClient

PARAMS = str(Path(__file__).resolve().parents[2] / "params" / "depth_mask_node.yaml")
FRAME_ID = "camera_color_optical_frame"


@pytest.fixture(scope="module")
def frame():
    return next(iter(cell_frames([4], n_objects=8)))


def _publish(
    client,
    publishers,
    rgb,
    depth,
    K,
    width=None,
    height=None,
    frame_id=FRAME_ID,
    rgb_encoding="rgb8",
):
    header = Header(stamp=client.node.get_clock().now().to_msg(), frame_id=frame_id)
    h, w = depth.shape
    info = CameraInfo(
        header=Header(stamp=header.stamp, frame_id=FRAME_ID), width=width or w, height=height or h
    )
    info.k = [float(v) for v in K.reshape(-1)]
    if rgb_encoding == "rgb8":
        image = numpy_to_image(rgb, "rgb8", header)
    else:  # a foreign encoding with a plausible buffer
        image = Image(
            header=header,
            height=h,
            width=w,
            encoding=rgb_encoding,
            step=6 * w,
            data=bytes(6 * w * h),
        )
    publishers["info"].publish(info)
    publishers["depth"].publish(numpy_to_image(depth.astype(np.float32), "32FC1", header))
    publishers["rgb"].publish(image)
    return header.stamp


def _detect(client, stamp, timeout_s=8.0):
    return client.call(
        DetectInstances,
        "detect_instances",
        DetectInstances.Request(not_before=stamp, timeout_s=timeout_s),
        timeout_s=60.0,
    )


def _empty_floor_window(frame, size: int) -> tuple[slice, slice]:
    """Rows and columns of a ``size`` x ``size`` px window of bare bin floor, at least 15 px
    from any object and inside the bin's inner footprint."""
    from scipy import ndimage

    from rgbsq.perception.camera import point_map

    points = point_map(frame.depth, frame.intrinsics).reshape(-1, 3)
    local = frame.bin_geometry.to_bin(points, frame.T_world_camera).reshape(*frame.depth.shape, 3)
    lx, ly, _ = frame.bin_geometry.inner_size
    inner = (np.abs(local[..., 0]) < lx / 2 - 0.03) & (np.abs(local[..., 1]) < ly / 2 - 0.03)
    clear = ndimage.distance_transform_edt(frame.segmentation == 0) > 15 + size
    rows, cols = np.nonzero(inner & clear)
    assert len(rows), "the test frame has no bare floor"
    r, c = rows[len(rows) // 2], cols[len(cols) // 2]
    return slice(r, r + size), slice(c, c + size)


def test_depth_mask_node_clouds_and_bad_input(node_graph, ros_context, frame):
    node = node_graph.start(NodeSpec("rgbsq_perception", "depth_mask_node", PARAMS))
    client = RosTestClient(ros_context)
    qos = qos_profile_sensor_data
    publishers = {
        "rgb": client.node.create_publisher(Image, "camera/color/image_raw", qos),
        "info": client.node.create_publisher(CameraInfo, "camera/color/camera_info", qos),
        "depth": client.node.create_publisher(Image, "camera/depth/image_raw", qos),
    }
    K = frame.intrinsics.K
    try:
        # a stale request: nothing newer than "now + 1 h" arrives in time
        future = client.node.get_clock().now().to_msg()
        future.sec += 3600
        stale = _detect(client, future, timeout_s=0.5)
        assert not stale.success and "stamped after the request" in stale.message

        def detect_after_publishing(depth=frame.depth, **kwargs):
            """Stream the frame at 5 Hz like a camera (best-effort frames may drop) and ask for
            the first one stamped after the request."""
            stop = threading.Event()

            def camera():
                while not stop.wait(0.2):
                    _publish(client, publishers, frame.rgb, depth, K, **kwargs)

            thread = threading.Thread(target=camera, daemon=True)
            thread.start()
            try:
                return _detect(client, client.node.get_clock().now().to_msg(), timeout_s=20.0)
            finally:
                stop.set()
                thread.join()

        good = detect_after_publishing()
        assert good.success, good.message
        clouds = good.clouds
        ids_true = set(np.unique(frame.segmentation)) - {0}
        assert abs(len(clouds.instances) - len(ids_true)) <= 2
        T_world_camera = transform_msg_to_matrix(clouds.world_from_camera)
        np.testing.assert_allclose(T_world_camera, frame.T_world_camera, atol=1e-6)
        b = frame.bin_geometry
        for instance in clouds.instances:
            world = transform_points(T_world_camera, pointcloud2_to_xyz(instance.cloud))
            assert len(world) >= 50 and instance.mask_area >= len(world) // 2
            local = transform_points(np.linalg.inv(b.T_world_bin), world)
            assert np.all(local[:, 2] > 0.0), "bin floor removed"

        # a 10x10 px piece 3 cm above an empty stretch of floor: too small for an instance,
        # it comes back as unsegmented bin content, in the camera frame
        rows, cols = _empty_floor_window(frame, 10)
        patched = frame.depth.copy()
        patched[rows, cols] -= 0.03
        with_piece = detect_after_publishing(depth=patched)
        assert with_piece.success, with_piece.message
        assert with_piece.clouds.unsegmented.header.frame_id == FRAME_ID
        loose = pointcloud2_to_xyz(with_piece.clouds.unsegmented)
        u, v = (frame.intrinsics.project(loose.astype(float)) + 0.5).astype(int).T
        on_piece = (u >= cols.start) & (u < cols.stop) & (v >= rows.start) & (v < rows.stop)
        assert on_piece.sum() >= 80, (on_piece.sum(), len(loose))
        np.testing.assert_allclose(loose[on_piece, 2], patched[rows, cols].mean(), atol=2e-3)
        plain = pointcloud2_to_xyz(good.clouds.unsegmented)
        if len(plain):
            u, v = (frame.intrinsics.project(plain.astype(float)) + 0.5).astype(int).T
            assert not np.any(
                (u >= cols.start) & (u < cols.stop) & (v >= rows.start) & (v < rows.stop)
            )

        # bad inputs: a clear diagnostic each, and the node keeps serving
        nan_depth = np.full_like(frame.depth, np.nan)
        cases = [
            (dict(rgb_encoding="bgr16"), "encoding"),
            (dict(width=320), "CameraInfo"),
            (dict(frame_id="other_frame"), "frame"),
        ]
        for kwargs, words in cases:
            response = detect_after_publishing(**kwargs)
            assert not response.success and "bad input" in response.message, (
                kwargs,
                response.message,
                node.log_tail(),
            )
            assert words in response.message
        response = detect_after_publishing(depth=nan_depth)
        assert not response.success and "bad input" in response.message, response.message
        assert node.alive
        assert detect_after_publishing().success
    finally:
        client.close()
