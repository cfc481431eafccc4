"""A small in-process rclpy client for node tests: wait for topics, call services and actions
with timeouts, on an isolated context (see the ``ros_context`` fixture)."""

from __future__ import annotations

import threading
import time

from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node

from rgbsq_grasping.action_client import RaceFreeActionClient


class RosTestClient:
    """Owns a node and a background executor thread; call :meth:`close` at the end."""

    def __init__(self, context, name: str = "test_client") -> None:
        self.node = Node(name, context=context)
        self.executor = MultiThreadedExecutor(num_threads=2, context=context)
        self.executor.add_node(self.node)
        self._action_clients: dict[tuple[type, str], RaceFreeActionClient] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, args=(context,), daemon=True)
        self._thread.start()

    def _spin(self, context) -> None:
        # our own loop, not executor.spin(): close() ends it before shutting the executor down.
        # rclpy's shutdown() does not wait for a spinning thread and destroys its guard
        # condition under it; a test teardown hung at 100 % CPU for 15 minutes with the spin
        # thread still inside a wait after shutdown()
        while not self._stop.is_set() and context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def wait_for_message(
        self, msg_type, topic: str, qos=10, timeout_s: float = 30.0, predicate=lambda m: True
    ):
        got: list = []
        event = threading.Event()

        def callback(msg):
            if not event.is_set() and predicate(msg):
                got.append(msg)
                event.set()

        subscription = self.node.create_subscription(msg_type, topic, callback, qos)
        try:
            if not event.wait(timeout_s):
                raise TimeoutError(f"no message on {topic} within {timeout_s} s")
            return got[0]
        finally:
            self.node.destroy_subscription(subscription)

    def call(self, srv_type, name: str, request, timeout_s: float = 30.0):
        client = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout_s):
                raise TimeoutError(f"service {name} not available within {timeout_s} s")
            future = client.call_async(request)
            deadline = time.monotonic() + timeout_s
            while not future.done():
                if time.monotonic() > deadline:
                    raise TimeoutError(f"service {name} did not answer within {timeout_s} s")
                time.sleep(0.01)
            return future.result()
        finally:
            self.node.destroy_client(client)

    def send_goal(self, action_type, name: str, goal, timeout_s: float = 60.0, feedback=None):
        """Returns (accepted, status, result).

        One action client per action, kept until :meth:`close`, as a node keeps its clients: a
        client made afresh for each goal sees the server at once (``wait_for_server``) while
        the server may not have matched the new client's response reader yet, and under load
        a goal response (a rejection, sent right away) was lost that way (no response within
        60 s in a fresh-clone CI run)."""
        client = self._action_clients.get((action_type, name))
        if client is None:
            client = RaceFreeActionClient(self.node, action_type, name)
            self._action_clients[(action_type, name)] = client
        if not client.wait_for_server(timeout_sec=timeout_s):
            raise TimeoutError(f"action {name} not available within {timeout_s} s")
        goal_future = client.send_goal_async(goal, feedback_callback=feedback)
        handle = _wait(goal_future, timeout_s, f"goal response of {name}")
        if not handle.accepted:
            return False, None, None
        result = _wait(handle.get_result_async(), timeout_s, f"result of {name}")
        return True, result.status, result.result

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        for client in self._action_clients.values():
            client.destroy()
        self.executor.shutdown()
        self.node.destroy_node()


def _wait(future, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while not future.done():
        if time.monotonic() > deadline:
            raise TimeoutError(f"no {what} within {timeout_s} s")
        time.sleep(0.01)
    return future.result()
