"""JointStateListener: /joint_states on a node and executor of their own; the parent's names."""

from __future__ import annotations

import threading
import time

import pytest

rclpy = pytest.importorskip("rclpy", reason="needs the ROS workspace (make test)")

from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from rgbsq_grasping.joint_state_listener import JointStateListener  # noqa: E402


@pytest.fixture
def remapped_context(ros_domain):
    """A context whose command line renames every node and remaps /joint_states, as
    ``ros2 run ... --ros-args -r __node:=cell_a -r /joint_states:=/robot_a/joint_states``."""
    context = rclpy.context.Context()
    remaps = ["-r", "__node:=cell_a", "-r", "/joint_states:=/robot_a/joint_states"]
    args = ["test", "--ros-args", *remaps]
    rclpy.init(args=args, context=context, domain_id=ros_domain)
    yield context
    rclpy.try_shutdown(context=context)


def _wait_for(condition, timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.02)
    return condition()


def test_messages_on_the_parents_remapped_topic_reach_the_callback_on_the_listeners_thread(
    remapped_context,
):
    parent = Node("controller", context=remapped_context)
    received: list[tuple[list[float], str]] = []
    listener = JointStateListener(
        parent, lambda m: received.append((list(m.position), threading.current_thread().name))
    )
    publisher_node = Node("publisher", context=remapped_context, use_global_arguments=False)
    try:
        assert parent.get_name() == "cell_a"
        assert listener.topic == "/robot_a/joint_states"
        # one node each, no name given twice (the listener ignores the __node:= remap)
        assert _wait_for(lambda: {"cell_a", "cell_a_joint_states"} <= set(parent.get_node_names()))
        assert parent.get_node_names().count("cell_a") == 1
        publisher = publisher_node.create_publisher(JointState, "/robot_a/joint_states", 10)
        # nobody spins the parent: the listener's own executor delivers
        assert _wait_for(lambda: publisher.get_subscription_count() == 1)
        message = JointState(name=["shoulder_pan_joint"], position=[0.25])
        assert _wait_for(lambda: (publisher.publish(message), bool(received))[1], 10.0)
        positions, thread_name = received[0]
        assert positions == [0.25]
        assert thread_name == "cell_a_joint_states"
    finally:
        listener.destroy()
        publisher_node.destroy_node()
        parent.destroy_node()


def test_destroy_stops_the_thread_and_leaves_the_graph(ros_context):
    parent = Node("planner", context=ros_context)
    listener = JointStateListener(parent, lambda m: None)
    try:
        assert _wait_for(lambda: "planner_joint_states" in parent.get_node_names())
        listener.destroy()
        listener.destroy()  # idempotent
        assert not listener._thread.is_alive()
        assert _wait_for(lambda: "planner_joint_states" not in parent.get_node_names())
    finally:
        parent.destroy_node()
