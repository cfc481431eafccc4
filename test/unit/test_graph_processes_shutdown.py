"""Stopping a NodeGraph: all nodes at once with one deadline, and on SIGTERM/SIGHUP of the parent.

No ROS: the nodes are plain ``python -c`` sleepers started through the same classes (a NodeSpec
whose command is given directly). Every child carries a marker argument, so "still alive" and the
clean-up only ever look at processes this test started, even if a pid is reused.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
import uuid
from pathlib import Path

import pytest

import rgbsq
from rgbsq.graph.processes import NodeGraph, NodeSpec, wait_until

SRC = Path(rgbsq.__file__).resolve().parents[1]  # the parent processes run this same code

# Each prints "ready" once its signal handling is in place (a signal before that would kill it).
EXIT_3_ON_SIGINT = (
    "import signal, sys, time\n"
    "signal.signal(signal.SIGINT, lambda *_: sys.exit(3))\n"
    "print('ready', flush=True)\n"
    "time.sleep(600)\n"
)
IGNORE_SIGINT = (
    "import signal, time\n"
    "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
    "print('ready', flush=True)\n"
    "time.sleep(600)\n"
)
# A shim with its node in the same process group (like `ros2 run`); SIG_IGN is inherited.
IGNORE_SIGINT_WITH_GRANDCHILD = (
    "import signal, subprocess, sys, time\n"
    "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
    "sleeper = [sys.executable, '-c', 'import time; time.sleep(600)', sys.argv[1]]\n"
    "child = subprocess.Popen(sleeper)\n"
    "print('ready', child.pid, flush=True)\n"
    "time.sleep(600)\n"
)
NOTE_SIGINT = (
    "import signal, time\n"
    "signal.signal(signal.SIGINT, lambda *_: print('got SIGINT', flush=True))\n"
    "print('ready', flush=True)\n"
    "time.sleep(600)\n"
)


@dataclasses.dataclass(frozen=True)
class ArgvSpec(NodeSpec):
    """A node spec that runs ``argv`` as given instead of ``ros2 run``."""

    argv: tuple[str, ...] = ()

    def command(self) -> list[str]:
        return list(self.argv)


def _spec(name: str, code: str, marker: str) -> ArgvSpec:
    return ArgvSpec("none", name, name=name, argv=(sys.executable, "-c", code, marker))


def _running_with_marker(pids: list[int], marker: str) -> list[int]:
    """Those of ``pids`` that are still running (not zombies) and carry ``marker``."""
    alive = []
    for pid in pids:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        if stat.rsplit(")", 1)[1].split()[0] != "Z" and marker in cmdline:
            alive.append(pid)
    return alive


def _kill_leftovers(pids: list[int], marker: str) -> None:
    for pid in _running_with_marker(pids, marker):
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


@pytest.fixture
def marker() -> str:
    return f"rgbsq-shutdown-test-{uuid.uuid4().hex}"


def _wait_ready(nodes) -> None:
    assert wait_until(lambda: all("ready" in n.log_tail() for n in nodes), 30.0), [
        n.log_tail() for n in nodes
    ]


def test_group_stop_signals_all_nodes_at_once_with_one_deadline(tmp_path, marker):
    graph = NodeGraph(os.environ, tmp_path / "logs")
    try:
        nodes = [graph.start(_spec("obeys", EXIT_3_ON_SIGINT, marker))]
        nodes += [graph.start(_spec(f"deaf_{k}", IGNORE_SIGINT, marker)) for k in range(3)]
        _wait_ready(nodes)
        started = time.monotonic()
        codes = graph.stop(timeout_s=2.0)
        took = time.monotonic() - started
    finally:
        graph.stop(timeout_s=0.1)
        _kill_leftovers([n.process.pid for n in nodes], marker)
    # each node's own exit code, in reverse start order as before
    assert list(codes.items()) == [("deaf_2", -15), ("deaf_1", -15), ("deaf_0", -15), ("obeys", 3)]
    assert graph.nodes == {}
    assert all(n._log.closed for n in nodes)
    # One after another, the three SIGINT-deaf nodes would wait 2 s each (>= 6 s); together
    # they share one 2 s deadline, then SIGTERM ends them at once.
    assert 1.9 <= took < 4.5, f"stopping took {took:.2f} s"


def _parent_script(tmp_path: Path, marker: str, stop_timeout_s: float) -> Path:
    script = tmp_path / "parent.py"
    script.write_text(
        textwrap.dedent(
            f"""
            import json, os, signal, sys, time
            # the test is about signals at their default disposition: a runner started under
            # nohup (SIGHUP ignored, inherited) would otherwise keep this parent alive
            signal.signal(signal.SIGHUP, signal.SIG_DFL)
            sys.path.insert(0, {str(Path(__file__).parent)!r})
            from test_graph_processes_shutdown import (
                EXIT_3_ON_SIGINT, IGNORE_SIGINT, IGNORE_SIGINT_WITH_GRANDCHILD, NOTE_SIGINT, _spec,
            )
            from rgbsq.graph.processes import NodeGraph, wait_until

            marker = {marker!r}
            graph = NodeGraph(os.environ, {str(tmp_path / "logs")!r})
            try:
                nodes = [
                    graph.start(_spec("obeys", EXIT_3_ON_SIGINT, marker)),
                    graph.start(_spec("deaf", IGNORE_SIGINT, marker)),
                    graph.start(_spec("shim", IGNORE_SIGINT_WITH_GRANDCHILD, marker)),
                    graph.start(_spec("noting", NOTE_SIGINT, marker)),
                ]
                assert wait_until(lambda: all("ready" in n.log_tail() for n in nodes), 30.0)
                pids = [n.process.pid for n in nodes]
                pids.append(int(nodes[2].log_tail().split()[-1]))  # the shim's child
                with open({str(tmp_path / "pids.tmp")!r}, "w") as f:
                    json.dump(pids, f)
                os.replace({str(tmp_path / "pids.tmp")!r}, {str(tmp_path / "pids.json")!r})
                while True:
                    time.sleep(0.1)
            finally:
                graph.stop(timeout_s={stop_timeout_s!r})
            """
        )
    )
    return script


def _start_parent(tmp_path: Path, marker: str, stop_timeout_s: float):
    script = _parent_script(tmp_path, marker, stop_timeout_s)
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")])
    )
    stderr = open(tmp_path / "parent.err", "wb")
    parent = subprocess.Popen(
        [sys.executable, str(script), marker], env=env, stdout=stderr, stderr=stderr
    )
    stderr.close()
    pids_file = tmp_path / "pids.json"
    ok = wait_until(lambda: pids_file.is_file() or parent.poll() is not None, 60.0)
    assert ok and pids_file.is_file(), (tmp_path / "parent.err").read_text()
    return parent, json.loads(pids_file.read_text())


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_parent_killed_by_signal_stops_every_node_first(tmp_path, marker, sig):
    parent, pids = _start_parent(tmp_path, marker, stop_timeout_s=1.0)
    try:
        assert len(_running_with_marker(pids, marker)) == 5
        parent.send_signal(sig)
        parent.wait(timeout=30.0)
        err = (tmp_path / "parent.err").read_text()
        # With the default action the parent would die at once and leave all five running.
        assert _running_with_marker(pids, marker) == [], err
        assert f"received {signal.Signals(sig).name}" in err  # it unwound through `finally`
        assert "got SIGINT" in (tmp_path / "logs" / "noting.log").read_text()  # SIGINT first
    finally:
        parent.kill()
        parent.wait()
        _kill_leftovers(pids, marker)


def test_second_signal_during_the_stop_hurries_it_and_still_stops_all(tmp_path, marker):
    parent, pids = _start_parent(tmp_path, marker, stop_timeout_s=120.0)
    noting_log = tmp_path / "logs" / "noting.log"
    try:
        parent.send_signal(signal.SIGTERM)
        # the stop has begun: the nodes got SIGINT and would now be waited on for up to 120 s
        assert wait_until(lambda: "got SIGINT" in noting_log.read_text(), 30.0), (
            tmp_path / "parent.err"
        ).read_text()
        started = time.monotonic()
        parent.send_signal(signal.SIGTERM)
        parent.wait(timeout=60.0)
        took = time.monotonic() - started
        assert _running_with_marker(pids, marker) == []
        assert took < 60.0  # (SIGTERM wait + SIGKILL wait is 6 s at most; 120 s ignored)
    finally:
        parent.kill()
        parent.wait()
        _kill_leftovers(pids, marker)


def test_signal_handlers_held_while_nodes_run_then_restored(tmp_path, marker):
    saved = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP)}
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)  # as under nohup: must stay ignored
    graph = NodeGraph(os.environ, tmp_path / "logs")
    nodes = []
    try:
        nodes.append(graph.start(_spec("bridge", EXIT_3_ON_SIGINT, marker)))
        nodes.append(graph.start(_spec("controller", EXIT_3_ON_SIGINT, marker)))
        assert callable(signal.getsignal(signal.SIGTERM))
        assert signal.getsignal(signal.SIGHUP) == signal.SIG_IGN
        _wait_ready(nodes)
        graph.stop(["controller"])  # as the harness does after each scene: bridge still runs
        assert callable(signal.getsignal(signal.SIGTERM))
        graph.stop()
        assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
        assert signal.getsignal(signal.SIGHUP) == signal.SIG_IGN

        # off the main thread nothing is installed (and nothing fails)
        def in_thread() -> None:
            other = NodeGraph(os.environ, tmp_path / "logs_thread")
            nodes.append(other.start(_spec("threaded", EXIT_3_ON_SIGINT, marker)))
            _wait_ready(nodes[-1:])
            nodes.append(other.stop())

        worker = threading.Thread(target=in_thread)
        worker.start()
        worker.join(60.0)
        assert nodes[-1] == {"threaded": 3}
        assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
    finally:
        graph.stop(timeout_s=0.1)
        for sig, handler in saved.items():
            signal.signal(sig, handler)
        _kill_leftovers([n.process.pid for n in nodes if hasattr(n, "process")], marker)
