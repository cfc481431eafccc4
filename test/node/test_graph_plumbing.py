"""Node-graph plumbing: three of our nodes as separate `ros2 run` processes.

depth_mask_node -> instance_clouds (InstanceCloudArray topic) -> sq_fitting_node -> superquadrics
(SuperquadricArray topic); grasp_planner_node -> detect_instances -> fit_superquadrics (chained
rgbsq_msgs services) for plan_grasp. The test process only plays the camera (a rendered frame of
a seeded cell scene) and shuts everything down: SIGINT, exit code 0, no stray process left.
The fitting node runs the optimisation-only method, so no trained network is needed.
"""

from __future__ import annotations

import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rgbsq_msgs", reason="needs the ROS workspace (make test)")

from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header

from rgbsq.graph import NodeSpec
from rgbsq.perception.sim_frames import cell_frames
from rgbsq.rosconv import finite_xyz_or_empty, msg_to_superquadric, numpy_to_image
from rgbsq.sim.cell import Cell
from rgbsq.sim.config import CellConfig
from rgbsq_msgs.msg import SuperquadricArray
from rgbsq_msgs.srv import PlanGrasp
from test.helpers.ros_client import RosTestClient

PARAMS = Path(__file__).resolve().parents[2] / "params"
FRAME_ID = "camera_color_optical_frame"


@pytest.fixture(scope="module")
def scene():
    """A rendered frame of 3 objects and their true SQs (world frame)."""
    cell = Cell(CellConfig(robot="off"))
    try:
        frame = next(iter(cell_frames([2], n_objects=3, cell=cell)))
        return frame, list(cell.gt_superquadrics_world().values())
    finally:
        cell.close()


def _camera(client, frame, stop: threading.Event) -> None:
    qos = qos_profile_sensor_data
    rgb_pub = client.node.create_publisher(Image, "camera/color/image_raw", qos)
    info_pub = client.node.create_publisher(CameraInfo, "camera/color/camera_info", qos)
    depth_pub = client.node.create_publisher(Image, "camera/depth/image_raw", qos)
    h, w = frame.depth.shape
    while not stop.wait(0.2):
        header = Header(stamp=client.node.get_clock().now().to_msg(), frame_id=FRAME_ID)
        info = CameraInfo(header=header, width=w, height=h)
        info.k = [float(v) for v in frame.intrinsics.K.reshape(-1)]
        info_pub.publish(info)
        depth_pub.publish(numpy_to_image(frame.depth.astype(np.float32), "32FC1", header))
        rgb_pub.publish(numpy_to_image(frame.rgb, "rgb8", header))


def test_three_nodes_exchange_topics_and_chained_services_and_stop_cleanly(
    node_graph, ros_context, scene
):
    frame, truth = scene
    nodes = [
        node_graph.start(
            NodeSpec(
                "rgbsq_perception",
                "depth_mask_node",
                str(PARAMS / "depth_mask_node.yaml"),
                {"stream": True},
            )
        ),
        node_graph.start(
            NodeSpec(
                "rgbsq_fitting",
                "sq_fitting_node",
                str(PARAMS / "sq_fitting_node.yaml"),
                {"method": "optim_only", "busy_wait_s": 60.0, "subscribe_clouds": True},
            )
        ),
        node_graph.start(
            NodeSpec(
                "rgbsq_grasping", "grasp_planner_node", str(PARAMS / "grasp_planner_node.yaml")
            )
        ),
    ]
    client = RosTestClient(ros_context)
    stop = threading.Event()
    camera = threading.Thread(target=_camera, args=(client, frame, stop), daemon=True)
    camera.start()
    try:
        # 1. topics between our nodes: depth_mask_node -> sq_fitting_node -> us
        array = client.wait_for_message(
            SuperquadricArray,
            "superquadrics",
            timeout_s=120.0,
            predicate=lambda m: len(m.superquadrics) > 0,
        )
        assert array.header.frame_id == "world"
        centres = np.array([msg_to_superquadric(s).translation for s in array.superquadrics])
        true_centres = np.array([sq.translation for sq in truth])
        nearest = np.min(np.linalg.norm(centres[:, None] - true_centres[None], axis=2), axis=1)
        assert len(centres) >= 2 and np.median(nearest) < 0.03

        # 2. chained services: plan_grasp -> detect_instances -> fit_superquadrics
        response = client.call(PlanGrasp, "plan_grasp", PlanGrasp.Request(), timeout_s=180.0)
        assert response.success, response.message
        stages = [t.stage for t in response.timings]
        top = [s for s in stages if "/" not in s]
        assert top == ["perception", "fitting", "planning", "total"]
        # each called node's own stages break its parent down (the image wait, the fit)
        assert "perception/wait_for_image" in stages
        assert any(s.startswith("fitting/") for s in stages)
        assert len(response.scene.superquadrics) >= 2
        assert response.grasp.top_down_score > 0.5
        assert 0.0 < response.grasp.width <= 0.085
        assert response.grasp.source in ("sq", "cloud")
        assert {g.source for g in response.alternatives} <= {"sq", "cloud"}
        # the bin content in no instance comes back in the world frame, for the pushes
        assert response.unsegmented.header.frame_id == "world"
        loose = finite_xyz_or_empty(response.unsegmented)
        bin_centre = CellConfig().source_bin.T_world_bin[:3, 3]
        assert np.all(np.abs(loose[:, :2] - bin_centre[:2]) < 0.25)
    finally:
        stop.set()
        camera.join()
        client.close()

    # 3. clean shutdown: SIGINT -> exit code 0, and no process of ours left behind
    codes = node_graph.stop()
    assert codes == {"grasp_planner_node": 0, "sq_fitting_node": 0, "depth_mask_node": 0}
    for node in nodes:
        leftover = subprocess.run(["pgrep", "-g", str(node.process.pid)], capture_output=True)
        assert leftover.stdout == b"", f"stray processes: {leftover.stdout!r}"
