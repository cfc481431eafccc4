"""PeriodicThread: the bridge's sensor streams on threads of their own, not executor timers."""

from __future__ import annotations

import threading
import time

import pytest

pytest.importorskip("rgbsq_sim_bridge", reason="needs the ROS workspace (make test)")

from rgbsq_sim_bridge.periodic import PeriodicThread


def test_calls_at_its_period_until_stopped():
    calls: list[float] = []
    stream = PeriodicThread("test_stream", 0.02, lambda: calls.append(time.monotonic()))
    time.sleep(0.5)
    stream.stop()
    n = len(calls)
    assert 10 <= n <= 30, n  # 25 at exactly 50 Hz; loose for a busy CI machine
    assert not stream.alive
    time.sleep(0.1)
    assert len(calls) == n  # nothing after stop
    stream.stop()  # idempotent


def test_an_overrunning_call_delays_the_next_without_a_burst():
    # the first call takes 15 periods; a schedule that caught up would then fire ~15 calls at
    # once, this one goes on at its period from where the slow call ended
    calls: list[float] = []
    ended: list[float] = []

    def first_slow() -> None:
        calls.append(time.monotonic())
        if len(calls) == 1:
            time.sleep(0.3)
            ended.append(time.monotonic())

    stream = PeriodicThread("test_slow", 0.02, first_slow)
    time.sleep(0.5)
    stream.stop()
    soon_after = [t for t in calls[1:] if t < ended[0] + 0.05]
    assert 1 <= len(soon_after) <= 4, [round(t - ended[0], 3) for t in calls[1:]]


def test_runs_on_its_named_thread_and_refuses_a_bad_period():
    names: list[str] = []
    done = threading.Event()

    def record() -> None:
        names.append(threading.current_thread().name)
        done.set()

    stream = PeriodicThread("camera", 0.05, record)
    assert done.wait(2.0)
    stream.stop()
    assert names[0] == "camera"
    with pytest.raises(ValueError, match="period_s"):
        PeriodicThread("bad", 0.0, record)
