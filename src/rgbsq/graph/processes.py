"""Node processes started with ``ros2 run`` and stopped the way ros2 launch does (SIGINT first).

While a :class:`NodeGraph` has nodes running, SIGTERM and SIGHUP of this process raise
:class:`Terminated` (a ``KeyboardInterrupt``) in the main thread, so a CI timeout or a ``kill``
unwinds through the same ``finally``/``with`` blocks as Ctrl-C and the nodes are stopped instead of
being orphaned (each node runs in its own process group, so nothing else would stop them).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import shutil
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path

from rgbsq.errors import ConfigError, RgbsqError

TERM_WAIT_S = 3.0  # after SIGTERM, before SIGKILL [s]
KILL_WAIT_S = 3.0  # after SIGKILL, before giving up on reaping [s]
_POLL_S = 0.05
_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class NodeProcessError(RgbsqError):
    """A node process failed to start, died, or did not stop in time."""


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP (``signum``) reached this process while nodes ran: unwinds like Ctrl-C."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"received {signal.Signals(signum).name}")
        self.signum = signum


@dataclasses.dataclass(frozen=True)
class NodeSpec:
    """One node to start: ``ros2 run PACKAGE EXECUTABLE --ros-args --params-file … -p k:=v``."""

    package: str
    executable: str
    params_file: str | None = None
    parameters: Mapping[str, object] = dataclasses.field(default_factory=dict)
    name: str | None = None  # node name override (-r __node:=name)
    remaps: Mapping[str, str] = dataclasses.field(default_factory=dict)  # -r from:=to

    def command(self) -> list[str]:
        ros2 = shutil.which("ros2")
        if ros2 is None:
            raise ConfigError("no `ros2` on PATH: run `make test` or source scripts/env.sh")
        cmd = [ros2, "run", self.package, self.executable, "--ros-args"]
        if self.params_file:
            if not Path(self.params_file).is_file():
                raise ConfigError(f"parameters file not found: {self.params_file}")
            cmd += ["--params-file", str(self.params_file)]
        for key, value in self.parameters.items():
            cmd += ["-p", f"{key}:={_param_literal(value)}"]
        for source, target in self.remaps.items():
            cmd += ["-r", f"{source}:={target}"]
        if self.name:
            cmd += ["-r", f"__node:={self.name}"]
        return cmd


def _param_literal(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple):
        return "[" + ",".join(_param_literal(v) for v in value) + "]"
    if isinstance(value, str):
        return value if value else "''"
    return repr(value)


class NodeProcess:
    """A running node; stdout and stderr go to ``log_path``."""

    def __init__(self, spec: NodeSpec, env: Mapping[str, str], log_dir: Path) -> None:
        self.spec = spec
        log_dir.mkdir(parents=True, exist_ok=True)
        self.log_path = log_dir / f"{spec.name or spec.executable}.log"
        self._log = open(self.log_path, "ab")
        self._log_start = self.log_path.stat().st_size  # earlier runs' lines stay in the file
        self.process = subprocess.Popen(
            spec.command(),
            env=dict(env),
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,  # its own process group: we signal the whole group
        )

    @property
    def alive(self) -> bool:
        return self.process.poll() is None

    def log_tail(self, lines: int = 40) -> str:
        try:
            text = self.log_path.read_text(errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-lines:])

    def logged_since_start(self) -> str:
        """What this process has written to its log so far (not what earlier runs left)."""
        try:
            with open(self.log_path, "rb") as f:
                f.seek(self._log_start)
                return f.read().decode(errors="replace")
        except OSError:
            return ""

    def stop(self, timeout_s: float = 10.0) -> int:
        """SIGINT the process group, wait, then SIGTERM/SIGKILL; returns the exit code."""
        key = self.spec.name or self.spec.executable
        return stop_all({key: self}, timeout_s)[key]

    def _signal_group(self, sig: int) -> None:
        try:
            os.killpg(self.process.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass


def stop_all(nodes: Mapping[str, NodeProcess], timeout_s: float = 10.0) -> dict[str, int]:
    """Stop several nodes together; returns each one's exit code (negative: killed by that signal).

    All process groups get SIGINT at once and share one ``timeout_s`` deadline; those still running
    then get SIGTERM (``TERM_WAIT_S``), then SIGKILL, so stopping takes at most about
    ``timeout_s + TERM_WAIT_S + KILL_WAIT_S`` however many nodes there are. A SIGINT, SIGTERM or
    SIGHUP reaching this process meanwhile ends the SIGINT wait early and is re-delivered once all
    are stopped: a second Ctrl-C hurries the stop instead of breaking it off.
    """
    codes: dict[str, int] = {}
    stuck: list[str] = []
    with _deferred_signals() as received:
        try:
            for sig, wait_s in (
                (signal.SIGINT, timeout_s),
                (signal.SIGTERM, TERM_WAIT_S),
                (signal.SIGKILL, KILL_WAIT_S),
            ):
                running = [n for n in nodes.values() if n.process.poll() is None]
                if not running:
                    break
                for node in running:
                    node._signal_group(sig)
                deadline = time.monotonic() + wait_s
                while any(n.process.poll() is None for n in running):
                    if time.monotonic() >= deadline or (sig == signal.SIGINT and received):
                        break
                    time.sleep(_POLL_S)
            # Children of the shim (the node itself) share the group; make sure none is left.
            for node in nodes.values():
                node._signal_group(signal.SIGKILL)
            deadline = time.monotonic() + KILL_WAIT_S
            for key, node in nodes.items():
                try:
                    codes[key] = node.process.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    stuck.append(f"{key} (pid {node.process.pid})")
        finally:
            for node in nodes.values():
                node._log.close()
    if stuck:
        raise NodeProcessError(f"nodes still not reaped after SIGKILL: {', '.join(stuck)}")
    return codes


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def _deferred_signals() -> Iterator[list[int]]:
    """Inside, SIGINT/SIGTERM/SIGHUP are only recorded (yielded list); on leaving, the handlers
    come back and each recorded signal is re-delivered once. Main thread only (elsewhere a no-op);
    an ignored signal stays ignored."""
    received: list[int] = []
    previous: dict[int, Callable | int] = {}
    if _in_main_thread():
        for sig in _STOP_SIGNALS:
            if signal.getsignal(sig) not in (signal.SIG_IGN, None):
                previous[sig] = signal.signal(sig, lambda signum, _frame: received.append(signum))
    try:
        yield received
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for sig in dict.fromkeys(received):
            signal.raise_signal(sig)


class _TerminationAsInterrupt:
    """SIGTERM/SIGHUP -> :class:`Terminated` while at least one holder (a graph with nodes) holds
    it. Installed only in the main thread and only over the default action: an ignored signal
    (``nohup``) or somebody's own handler is left alone; the default comes back when the last
    holder releases."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._holders = 0
        self._installed: set[int] = set()

    def hold(self) -> bool:
        """Returns whether held (False outside the main thread: nothing installed)."""
        if not _in_main_thread():
            return False
        with self._lock:
            if self._holders == 0:
                for sig in (signal.SIGTERM, signal.SIGHUP):
                    if signal.getsignal(sig) == signal.SIG_DFL:
                        signal.signal(sig, self._handler)
                        self._installed.add(sig)
            self._holders += 1
        return True

    def release(self) -> None:
        with self._lock:
            self._holders -= 1
            if self._holders == 0 and _in_main_thread():
                self._restore()  # elsewhere the handler restores itself when next called

    def _restore(self) -> None:
        for sig in self._installed:
            if signal.getsignal(sig) == self._handler:  # replaced since by someone else: theirs
                signal.signal(sig, signal.SIG_DFL)
        self._installed.clear()

    def _handler(self, signum: int, _frame: object) -> None:
        if self._holders > 0:
            raise Terminated(signum)
        self._restore()  # stale (released off the main thread): act as the default would
        signal.raise_signal(signum)


_TERMINATION = _TerminationAsInterrupt()


class NodeGraph:
    """Several node processes sharing one loopback-only ROS environment."""

    def __init__(self, env: Mapping[str, str], log_dir: Path) -> None:
        self.env = dict(env)
        self.log_dir = Path(log_dir)
        self.nodes: dict[str, NodeProcess] = {}
        self._holds_termination = False

    def start(self, spec: NodeSpec) -> NodeProcess:
        key = spec.name or spec.executable
        if key in self.nodes and self.nodes[key].alive:
            raise NodeProcessError(f"node {key} is already running")
        if not self._holds_termination:
            self._holds_termination = _TERMINATION.hold()
        try:
            with _deferred_signals():  # no interrupt between the fork and the bookkeeping
                node = NodeProcess(spec, self.env, self.log_dir)
                self.nodes[key] = node
        finally:
            self._release_if_idle()
        return node

    def _release_if_idle(self) -> None:
        if self._holds_termination and not self.nodes:
            self._holds_termination = False
            _TERMINATION.release()

    def check_alive(self) -> None:
        """Raise NodeProcessError naming any node that has exited, with its log tail."""
        for key, node in self.nodes.items():
            if not node.alive:
                raise NodeProcessError(
                    f"node {key} exited with {node.process.returncode}:\n{node.log_tail()}"
                )

    def stop(self, names: Sequence[str] | None = None, timeout_s: float = 10.0) -> dict[str, int]:
        """Stop the named nodes (default: all) together, see :func:`stop_all`: SIGINT to all,
        one shared ``timeout_s`` wait, then SIGTERM/SIGKILL; returns exit codes (reverse start
        order)."""
        keys = list(self.nodes) if names is None else list(names)
        stopping = {key: self.nodes[key] for key in reversed(keys)}  # KeyError before any stop
        for key in stopping:
            del self.nodes[key]
        try:
            return stop_all(stopping, timeout_s)
        finally:
            self._release_if_idle()

    def __enter__(self) -> NodeGraph:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def wait_until(predicate, timeout_s: float, period_s: float = 0.05) -> bool:
    """Poll ``predicate()`` until true or ``timeout_s`` passes; returns its last value."""
    deadline = time.monotonic() + timeout_s
    while True:
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(period_s)
