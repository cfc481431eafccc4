"""The evaluation starts its first scene only once every graph node has said it is ready.

No ROS: the nodes are plain ``python -c`` processes started through the same classes, logging
the line a ready rclpy node logs, late, never, or dying first.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time

from rgbsq.evaluation.harness import _not_ready, controller_crash
from rgbsq.graph.processes import NodeGraph, NodeSpec, wait_until


@dataclasses.dataclass(frozen=True)
class ArgvSpec(NodeSpec):
    """A node spec that runs ``argv`` as given instead of ``ros2 run``."""

    argv: tuple[str, ...] = ()

    def command(self) -> list[str]:
        return list(self.argv)


def _node(name: str, delay_s: float | None, exit_code: int | None = None) -> ArgvSpec:
    """Logs ready after ``delay_s`` (None: never), or exits with ``exit_code`` first."""
    lines = ["import sys, time", f"time.sleep({delay_s or 0.0})"]
    if exit_code is not None:
        lines += ["print('could not load the model', flush=True)", f"sys.exit({exit_code})"]
    elif delay_s is not None:
        lines += [f"print('[INFO] [0.0] [{name}]: ready (method=full)', flush=True)"]
    lines += ["time.sleep(60)"]
    return ArgvSpec("none", name, name=name, argv=(sys.executable, "-c", "\n".join(lines)))


def test_waits_for_a_slow_node_and_names_dead_or_silent_ones(tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    # an earlier run's log says ready: that must not count for the new process
    (logs / "slow.log").write_text("[INFO] [0.0] [slow]: ready (method=full)\n")
    graph = NodeGraph(os.environ, logs)
    try:
        graph.start(_node("fast", 0.0))
        graph.start(_node("slow", 2.0))
        started = time.monotonic()
        assert _not_ready(graph, ["fast", "slow"], timeout_s=30.0) == {}
        assert time.monotonic() - started > 1.5  # it waited for the slow one's own line
        graph.start(_node("silent", None))
        assert _not_ready(graph, ["fast", "silent"], timeout_s=1.0) == {
            "silent": "not ready after 1 s"
        }
        graph.start(_node("broken", 0.2, exit_code=2))
        assert _not_ready(graph, ["broken", "silent"], timeout_s=30.0) == {
            "broken": "could not load the model"
        }
    finally:
        graph.stop(timeout_s=2.0)


def test_a_controller_that_dies_before_its_summary_is_reported_with_its_last_words(tmp_path):
    def run(name: str, code: str) -> ArgvSpec:
        return ArgvSpec("none", name, name=name, argv=(sys.executable, "-c", code))

    graph = NodeGraph(os.environ, tmp_path / "logs")
    try:
        missing = "print('PackageNotFoundError: rgbsq-grasping', flush=True); raise SystemExit(1)"
        dead = graph.start(run("dead", missing))
        clean = graph.start(run("clean", "print('done')"))
        running = graph.start(run("running", "import time; time.sleep(60)"))
        assert wait_until(lambda: not dead.alive and not clean.alive, 30.0)
        assert controller_crash(dead, finished=False) == (
            "cell_controller exited with code 1: PackageNotFoundError: rgbsq-grasping"
        )
        assert controller_crash(dead, finished=True) is None  # its summary line was written
        assert controller_crash(clean, finished=False) is None
        assert controller_crash(running, finished=False) is None
    finally:
        graph.stop(timeout_s=2.0)
