"""An rclpy ActionClient whose goal, result and cancel responses cannot be lost to a race.

rclpy 7.1.x (Jazzy) sends a request and only then records its sequence number. An executor
thread that takes the response in between finds no pending request, logs "Ignoring unexpected
goal response" and drops it: the future never completes (ros2/rclpy#1123; fixed upstream by
ros2/rclpy#1308 and its backports, not yet in the Jazzy wheels we install). With a
MultiThreadedExecutor and a fast server (the simulated arm), this happened once or twice in
an 8-scene `rgbsq eval pick` run (about 120 rounds), each time a 10 s timeout and a lost round.

Here one lock covers sending + recording, and taking a response: a response that arrives
early waits until its request is recorded.
"""

from __future__ import annotations

import threading

from rclpy.action import ActionClient


class RaceFreeActionClient(ActionClient):
    """Drop-in for :class:`rclpy.action.ActionClient` (same constructor and methods)."""

    def __init__(self, *args, **kwargs) -> None:
        self._response_lock = threading.RLock()
        super().__init__(*args, **kwargs)

    def send_goal_async(self, goal, feedback_callback=None, goal_uuid=None):
        with self._response_lock:
            return super().send_goal_async(goal, feedback_callback, goal_uuid)

    def _cancel_goal_async(self, goal_handle):
        with self._response_lock:
            return super()._cancel_goal_async(goal_handle)

    def _get_result_async(self, goal_handle):
        with self._response_lock:
            return super()._get_result_async(goal_handle)

    def take_data(self):
        with self._response_lock:
            return super().take_data()
