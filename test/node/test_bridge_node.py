"""pybullet_bridge as a separate process (`ros2 run`): sensors, actions, services, and bad goals
that are rejected while the bridge keeps running."""

from __future__ import annotations

import math
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("rgbsq_msgs", reason="needs the ROS workspace (make test)")

from action_msgs.msg import GoalStatus
from builtin_interfaces.msg import Duration
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image, JointState
from trajectory_msgs.msg import JointTrajectoryPoint

from rgbsq.graph import NodeSpec
from rgbsq.graph.processes import wait_until
from rgbsq.robot import ur5e
from rgbsq.rosconv import image_to_numpy
from rgbsq_msgs.action import FollowJointTrajectory, ParallelGripperCommand
from rgbsq_msgs.srv import GetObjectPoses, ResetScene
from test.helpers.ros_client import RosTestClient

PARAMS = str(Path(__file__).resolve().parents[2] / "params" / "pybullet_bridge.yaml")
TRAJ = "scaled_joint_trajectory_controller/follow_joint_trajectory"
GRIP = "robotiq_gripper_controller/gripper_cmd"


@pytest.fixture
def bridge(node_graph, ros_context):
    node = node_graph.start(
        NodeSpec(
            "rgbsq_sim_bridge",
            "pybullet_bridge",
            PARAMS,
            {"initial_object_count": 3, "camera_rate_hz": 4.0},
        )
    )
    client = RosTestClient(ros_context)
    yield node, client
    client.close()


def _trajectory_goal(names, q, t=1.5):
    goal = FollowJointTrajectory.Goal()
    goal.trajectory.joint_names = list(names)
    sec = math.floor(t)
    goal.trajectory.points = [
        JointTrajectoryPoint(
            positions=[float(v) for v in q],
            time_from_start=Duration(sec=sec, nanosec=int((t - sec) * 1e9)),
        )
    ]
    return goal


def _gripper_goal(position):
    goal = ParallelGripperCommand.Goal()
    goal.command.name = ["robotiq_85_left_knuckle_joint"]
    goal.command.position = [float(position)]
    return goal


def test_bridge_sensors_actions_services_and_rejections(bridge):
    node, client = bridge
    # sensors: consistent frames, aligned depth in metres
    js = client.wait_for_message(JointState, "/joint_states", timeout_s=60.0)
    assert list(js.name) == [*ur5e.JOINT_NAMES, "robotiq_85_left_knuckle_joint"]
    rgb = client.wait_for_message(Image, "camera/color/image_raw", qos_profile_sensor_data)
    depth = client.wait_for_message(Image, "camera/depth/image_raw", qos_profile_sensor_data)
    info = client.wait_for_message(CameraInfo, "camera/color/camera_info", qos_profile_sensor_data)
    assert rgb.encoding == "rgb8" and depth.encoding == "32FC1"
    assert rgb.header.frame_id == depth.header.frame_id == info.header.frame_id != ""
    assert (info.width, info.height) == (depth.width, depth.height) and info.k[0] > 0
    z = image_to_numpy(depth)
    assert 0.3 < np.nanmedian(z) < 1.5

    q0 = np.array(js.position[:6])
    ok_goal = _trajectory_goal(ur5e.JOINT_NAMES, q0 + np.array([0.3, -0.1, 0.2, 0.0, 0.1, 0.0]))
    feedback = []
    accepted, status, result = client.send_goal(
        FollowJointTrajectory, TRAJ, ok_goal, feedback=feedback.append
    )
    assert accepted and status == GoalStatus.STATUS_SUCCEEDED and result.error_code == 0
    assert feedback, "feedback while moving"

    # bad goals: wrong names, NaN, joint limit — each rejected with a reason
    bad = [
        (
            _trajectory_goal([*ur5e.JOINT_NAMES[:5], "wrist_9_joint"], q0),
            FollowJointTrajectory.Result.INVALID_JOINTS,
        ),
        (
            _trajectory_goal(ur5e.JOINT_NAMES, [*q0[:5], float("nan")]),
            FollowJointTrajectory.Result.INVALID_GOAL,
        ),
        (
            _trajectory_goal(ur5e.JOINT_NAMES, [*q0[:2], 3.6, *q0[3:]], t=5.0),
            FollowJointTrajectory.Result.INVALID_GOAL,
        ),
    ]
    for goal, code in bad:
        accepted, status, result = client.send_goal(FollowJointTrajectory, TRAJ, goal)
        assert status == GoalStatus.STATUS_ABORTED and result.error_code == code
        assert result.error_string
    accepted, _, _ = client.send_goal(ParallelGripperCommand, GRIP, _gripper_goal(float("nan")))
    assert not accepted
    accepted, _, _ = client.send_goal(ParallelGripperCommand, GRIP, _gripper_goal(1.5))
    assert not accepted

    # the bridge still works after all that
    accepted, status, result = client.send_goal(ParallelGripperCommand, GRIP, _gripper_goal(0.8))
    assert accepted and status == GoalStatus.STATUS_SUCCEEDED and result.state.position[0] > 0.7
    assert node.alive

    # services: the same seed gives the same scene
    poses = []
    for _ in range(2):
        reset = client.call(
            ResetScene,
            "sim/reset_scene",
            ResetScene.Request(seed=5, object_set="builtin", object_count=4),
            timeout_s=120.0,
        )
        assert reset.success, reset.message
        state = client.call(GetObjectPoses, "sim/get_object_poses", GetObjectPoses.Request())
        assert state.success and len(state.instance_ids) == len(reset.instance_ids) >= 3
        assert all(state.in_source_bin) and not any(state.in_target_bin)
        assert all(sq.a1 > 0 for sq in state.ground_truth)
        poses.append([(p.position.x, p.position.y, p.position.z) for p in state.poses])
    # physics keeps running between the reset and the query: allow 0.1 mm of settling drift
    np.testing.assert_allclose(poses[0], poses[1], atol=1e-4)
    bad_reset = client.call(
        ResetScene,
        "sim/reset_scene",
        ResetScene.Request(seed=1, object_set="/no/such/dir", object_count=2),
    )
    assert not bad_reset.success and bad_reset.message
    assert wait_until(lambda: node.alive, 1.0)


def test_camera_images_are_stamped_when_the_scene_is_captured_not_when_published(ros_context):
    """The planner asks for an image stamped after its request, so a stamp must not be later
    than the scene the image shows: a render that takes a while (here 0.3 s) must not make an
    old scene look new."""
    from rclpy.parameter import Parameter
    from rclpy.time import Time

    from rgbsq_sim_bridge.pybullet_bridge import PyBulletBridge

    node = PyBulletBridge(
        context=ros_context,
        parameter_overrides=[Parameter("initial_object_count", value=0)],
    )
    try:
        for stream in node._streams:  # the camera's own thread would capture beside this test
            stream.stop()
        captured_at, published = [], []
        capture = node.session.capture

        def slow_capture():
            captured_at.append(node.get_clock().now())
            frame = capture()
            time.sleep(0.3)
            return frame

        node.session.capture = slow_capture
        node._rgb_pub = node._depth_pub = node._rgb_info_pub = SimpleNamespace(
            publish=published.append
        )
        node._depth_info_pub = node._seg_pub = node._rgb_pub
        node._publish_camera()
        assert len(captured_at) == 1 and len(published) == 5
        for msg in published:
            assert Time.from_msg(msg.header.stamp) <= captured_at[0], msg.header
    finally:
        node.destroy_node()
