"""/joint_states taken on a node and a single-threaded executor of their own, in a thread.

Why not a subscription of the node itself: on rclpy's MultiThreadedExecutor (Jazzy, rclpy 7.1)
every message of a subscription costs several passes of the executor's wait loop. The
subscription stays ready until a pool thread has taken the message, and the take and the end of
the callback each wake the loop again; each pass rebuilds the wait set in Python. Measured on
the 2-core machine with the simulated arm publishing about 36 Hz: the idle grasp planner spent
about 40 % of a core in that loop, competing with the simulator's physics for the CPU
(ros2/rclpy#1223 reports the same high load). A node with this one subscription and no
parameter services, on a :class:`SingleThreadedExecutor`, takes each message inline in its
single wait.

The callback runs on the listener's thread: guard what it shares with the node's other
callbacks, as with any callback of a multi-threaded executor.

Names: the listener node ``<node>_joint_states`` ignores the process's command-line arguments
(a ``-r __node:=name`` given to the parent would otherwise rename it too, and two nodes would
share one name); the topic is resolved by the parent, so the parent's remaps
(``-r /joint_states:=...``, global or addressed to its name) still apply.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from rclpy.executors import ExternalShutdownException, ShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

SPIN_TIMEOUT_S = 0.1  # longest wait of the listener's loop (how soon it notices a stop)


class JointStateListener:
    """Calls ``callback(msg)`` for every JointState on ``topic``, from its own thread."""

    def __init__(
        self,
        parent: Node,
        callback: Callable[[JointState], None],
        topic: str = "/joint_states",
        depth: int = 10,
    ) -> None:
        self._node = Node(
            f"{parent.get_name()}_joint_states",
            namespace=parent.get_namespace(),
            context=parent.context,
            use_global_arguments=False,
            start_parameter_services=False,
        )
        self.topic = parent.resolve_topic_name(topic)
        self._node.create_subscription(JointState, self.topic, callback, depth)
        self._executor = SingleThreadedExecutor(context=parent.context)
        self._executor.add_node(self._node)
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=self._spin, name=f"{parent.get_name()}_joint_states", daemon=True
        )
        self._thread.start()

    def _spin(self) -> None:
        try:
            while not self._stop.is_set() and self._node.context.ok():
                self._executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
        except (ExternalShutdownException, ShutdownException):
            pass

    def destroy(self) -> None:
        """Stop the thread, then the executor and the node (idempotent)."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=2.0 * SPIN_TIMEOUT_S + 1.0)
        self._executor.shutdown(timeout_sec=1.0)
        self._node.destroy_node()
