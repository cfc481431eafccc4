"""RaceFreeActionClient: a goal response taken while rclpy is still recording its request is
not dropped (ros2/rclpy#1123: the future would never complete)."""

from __future__ import annotations

import threading

import pytest

pytest.importorskip("rgbsq_msgs", reason="needs the ROS workspace (make test)")

from rclpy.node import Node

from rgbsq_grasping.action_client import RaceFreeActionClient
from rgbsq_msgs.action import FollowJointTrajectory


class _EarlyResponseHandle:
    """Stands in for the client's rcl handle: the response to a goal request is ready as soon
    as the request leaves, while ``send_goal_request`` itself returns only when released (the
    window in which rclpy has not yet recorded the request's sequence number)."""

    SEQUENCE = 7

    def __init__(self, real, response) -> None:
        self._real = real
        self._response = response
        self.sent = threading.Event()
        self.release = threading.Event()

    def __getattr__(self, name):
        return getattr(self._real, name)

    def send_goal_request(self, _request) -> int:
        self.sent.set()
        self.release.wait(5.0)
        return self.SEQUENCE

    def take_goal_response(self, _response_type):
        return self.SEQUENCE, self._response


def _run_to_end(coroutine) -> None:
    try:
        coroutine.send(None)
    except StopIteration:
        pass


def test_a_goal_response_that_arrives_early_completes_the_goal_future(ros_context):
    node = Node("race_free_action_client_test", context=ros_context)
    try:
        client = RaceFreeActionClient(node, FollowJointTrajectory, "arm")
        accepted = FollowJointTrajectory.Impl.SendGoalService.Response(accepted=True)
        handle = _EarlyResponseHandle(client._client_handle, accepted)
        client._client_handle = handle
        futures = []
        sender = threading.Thread(
            target=lambda: futures.append(client.send_goal_async(FollowJointTrajectory.Goal()))
        )
        sender.start()
        assert handle.sent.wait(5.0)
        # the executor's wait set reports the goal response, and nothing else, as ready
        client._is_goal_response_ready = True
        client._is_cancel_response_ready = client._is_result_response_ready = False
        client._is_feedback_ready = client._is_status_ready = False
        taken = []
        taker = threading.Thread(target=lambda: taken.append(client.take_data()))
        taker.start()
        taker.join(0.3)
        assert taker.is_alive(), "the response was taken before its request was recorded"
        handle.release.set()
        sender.join(5.0)
        taker.join(5.0)
        _run_to_end(client.execute(taken[0]))
        assert futures[0].done()
        assert futures[0].result().accepted
    finally:
        node.destroy_node()
