"""A wall-clock periodic call on a thread of its own, for the bridge's sensor streams.

Not an executor timer: on rclpy's MultiThreadedExecutor (Jazzy, rclpy 7.1) every tick of a timer
costs several passes of the executor's wait loop in Python, and in the bridge that loop shares
the interpreter lock with the physics thread. Measured with a SimSession stepping a 2 s arm
trajectory four times beside a node that published joint states at 50 Hz and camera frames at
5 Hz (a throwaway script, 2-core machine): the physics ran at 1.46x and 1.74x real time with
executor timers, 1.90x and 1.92x with these threads, and 2.70x with no publishing at all.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable


class PeriodicThread:
    """Calls ``fn()`` every ``period_s`` [s] of wall time until :meth:`stop`.

    A call that overruns its period delays the next one; the schedule does not try to catch up
    with a burst of calls. An exception from ``fn`` ends the thread (``fn`` handles what it can
    survive, as the bridge's camera does with a failed render).
    """

    def __init__(self, name: str, period_s: float, fn: Callable[[], None]) -> None:
        if not period_s > 0.0:
            raise ValueError(f"period_s must be > 0, got {period_s!r}")
        self.period_s = float(period_s)
        self._fn = fn
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        due = time.monotonic()
        while not self._stop.wait(max(0.0, due - time.monotonic())):
            self._fn()
            due = max(due + self.period_s, time.monotonic())

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop and wait up to ``timeout_s`` for a call in progress to end (idempotent)."""
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=timeout_s)

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()
