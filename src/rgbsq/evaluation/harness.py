"""Run the node graph over seeded scenes and collect the controller's pick logs.

Starts the bridge and (in ``graph`` mode) depth_mask_node, sq_fitting_node and
grasp_planner_node with ``ros2 run`` on a reserved, loopback-only ROS domain; per scene one
cell_controller run resets the scene (sim/reset_scene), clears the bin and writes a JSON-line log.
``oracle`` mode replaces perception, fitting and the planner node by planning on the simulator's
true SQs inside the controller (labelled in the output; SQ metrics are then not measured).
No ROS module is imported here: everything goes through processes and files.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rgbsq.cell.attribution import target_object_name
from rgbsq.cell.records import read_records
from rgbsq.errors import ConfigError
from rgbsq.evaluation.metrics import overall, picks_by_object, picks_by_source, scene_figures
from rgbsq.planners import PLANNER_KINDS

GRAPH_NODES = (
    ("rgbsq_perception", "depth_mask_node"),
    ("rgbsq_fitting", "sq_fitting_node"),
    ("rgbsq_grasping", "grasp_planner_node"),
)
READY_MARK = "]: ready"  # each node logs "ready (...)" once its services and topics are up
NODE_READY_TIMEOUT_S = 180.0  # a cold start of the fitting node (torch, the network) took 56 s


@dataclass(frozen=True)
class EvalOptions:
    """scenes: number of seeded scenes; seed: seed of the first (scene k uses seed + k);
    objects: builtin | random_urdfs | a folder; min/max_objects: objects per scene (inclusive);
    depth_noise: ideal | tof | mono; masks: geometric | ground_truth | sam2; planner: sq | obb |
    centroid; mode: graph | oracle | auto (graph when all its nodes are installed);
    time_budget_s: wall time for all scenes (each scene gets a share of what is left in
    proportion to its squared object count, :func:`scene_share`);
    max_attempts: picks per scene; max_pushes: the controller's max_pushes_in_a_row (pushes
    when no grasp is left; 0 = never); snapshot: save the camera image of each round;
    node_parameters: ``(executable, name, value)`` overrides of ``params/<executable>.yaml``
    for A/B runs (see :func:`parse_node_parameter`)."""

    scenes: int = 8
    seed: int = 0
    objects: str = "builtin"
    min_objects: int = 8
    max_objects: int = 15
    depth_noise: str = "ideal"
    masks: str = "geometric"
    planner: str = "sq"
    mode: str = "auto"
    time_budget_s: float = 1100.0
    max_attempts: int = 25
    max_pushes: int = 3
    snapshot: bool = False
    fitting_method: str = ""
    node_parameters: tuple[tuple[str, str, Any], ...] = ()

    def __post_init__(self) -> None:
        checks = {
            "depth_noise": ("ideal", "tof", "mono"),
            "masks": ("geometric", "ground_truth", "sam2"),
            "planner": PLANNER_KINDS,
            "mode": ("graph", "oracle", "auto"),
        }
        for name, allowed in checks.items():
            if getattr(self, name) not in allowed:
                raise ConfigError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        if self.scenes < 1 or not 1 <= self.min_objects <= self.max_objects <= 40:
            raise ConfigError(
                f"need scenes >= 1 and 1 <= min_objects <= max_objects <= 40, got {self.scenes}, "
                f"{self.min_objects}..{self.max_objects}"
            )
        if not 0 <= self.max_pushes <= 10:
            raise ConfigError(f"max_pushes must be in [0, 10], got {self.max_pushes}")
        for node, name, _ in self.node_parameters:
            if node not in TUNABLE_NODES:
                raise ConfigError(f"--set: unknown node {node!r}; one of {TUNABLE_NODES}")
            owner = HARNESS_OWNED.get((node, name))
            if owner:
                raise ConfigError(f"--set {node}.{name}: set by the harness ({owner})")

    def parameters_for(self, node: str, base: dict[str, Any]) -> dict[str, Any]:
        """``base`` (the harness's own parameters of ``node``) with this run's overrides."""
        return {**base, **{k: v for n, k, v in self.node_parameters if n == node}}


TUNABLE_NODES = (
    "pybullet_bridge",
    "depth_mask_node",
    "sq_fitting_node",
    "grasp_planner_node",
    "cell_controller",
)
# parameters the harness sets itself: an override would break the run or bypass its option
HARNESS_OWNED = {
    ("pybullet_bridge", "depth_noise"): "use --depth-noise",
    ("pybullet_bridge", "initial_object_count"): "scenes are reset by the controller",
    ("depth_mask_node", "mask_backend"): "use --masks",
    ("sq_fitting_node", "method"): "use --fitting-method",
    ("grasp_planner_node", "planner"): "use --planner",
    ("cell_controller", "max_attempts"): "use --max-attempts",
    ("cell_controller", "max_pushes_in_a_row"): "use --max-pushes",
    ("cell_controller", "oracle_planner"): "use --planner",
    **{
        ("cell_controller", k): "per scene"
        for k in (
            "autostart",
            "exit_when_done",
            "reset_seed",
            "reset_object_set",
            "reset_object_count",
            "log_file",
            "planner_mode",
            "max_rounds",
            "snapshot_dir",
        )
    },
}


def parse_node_parameter(text: str, root: Path) -> tuple[str, str, Any]:
    """``EXECUTABLE.NAME=VALUE`` (e.g. ``grasp_planner_node.rest_on_support=false``) as
    ``(executable, name, value)``; VALUE is read as YAML (``false``, ``0.4``, ``[1, 2]``, ``abc``).
    NAME must be a parameter of ``params/<executable>.yaml``, so a typo is an error, not a
    silently ignored override."""
    import yaml

    key, sep, raw = text.partition("=")
    node, dot, name = key.strip().partition(".")
    if not sep or not dot or not name:
        raise ConfigError(f"--set wants EXECUTABLE.NAME=VALUE, got {text!r}")
    if node not in TUNABLE_NODES:
        raise ConfigError(f"--set: unknown node {node!r}; one of {TUNABLE_NODES}")
    declared = yaml.safe_load(Path(_params(root, node)).read_text())[node]["ros__parameters"]
    if name not in declared:
        raise ConfigError(
            f"--set: {node} has no parameter {name!r} in params/{node}.yaml; "
            f"it has {sorted(declared)}"
        )
    value = yaml.safe_load(raw) if raw.strip() else ""
    if not isinstance(value, bool | int | float | str | list):
        raise ConfigError(f"--set {key}: {raw!r} is not a parameter value")
    if (
        isinstance(declared[name], float)
        and isinstance(value, int)
        and not isinstance(value, bool)
    ):
        value = float(value)  # a ROS double parameter rejects an integer literal
    return node, name, value


def installed_executables(env: dict[str, str]) -> set[tuple[str, str]]:
    """(package, executable) pairs found under lib/<package>/ of AMENT_PREFIX_PATH."""
    found = set()
    for prefix in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        lib = Path(prefix) / "lib"
        if lib.is_dir():
            for pkg in lib.iterdir():
                if pkg.is_dir():
                    found |= {(pkg.name, f.name) for f in pkg.iterdir() if f.is_file()}
    return found


def resolve_mode(opts: EvalOptions, env: dict[str, str]) -> tuple[str, str]:
    """(mode, note): graph when asked or when every graph node is installed, else oracle."""
    missing = [f"{p}/{e}" for p, e in GRAPH_NODES if (p, e) not in installed_executables(env)]
    if opts.mode == "graph" and missing:
        raise ConfigError(f"--mode graph needs nodes that are not installed: {missing}")
    if opts.mode == "oracle" or (opts.mode == "auto" and missing):
        why = f"missing nodes {missing}" if missing else "requested"
        return "oracle", (
            f"ORACLE PIPELINE ({why}): grasps planned on the simulator's TRUE superquadrics "
            "inside cell_controller; no perception, no fitting; SQ metrics not measured"
        )
    return (
        "graph",
        "full node graph: bridge -> depth_mask_node -> sq_fitting_node -> "
        "grasp_planner_node -> cell_controller",
    )


def _params(root: Path, name: str) -> str:
    return str(root / "params" / f"{name}.yaml")


def scene_plan(opts: EvalOptions) -> list[tuple[int, int]]:
    """(seed, object count) per scene, drawn reproducibly from ``opts.seed``."""
    rng = np.random.default_rng(opts.seed)
    counts = rng.integers(opts.min_objects, opts.max_objects + 1, size=opts.scenes)
    return [(opts.seed + k, int(n)) for k, n in enumerate(counts)]


SHARE_EXPONENT = 2.0  # a scene's wall time grows about like (object count) ** this


def scene_share(left_s: float, objects_left: list[int]) -> float:
    """Wall time [s] for the next scene: what is left of the budget, split in proportion to the
    squared object counts of the scenes still to run (``objects_left[0]`` is the next one).

    Squared: a scene of more objects takes more rounds, and each round is slower (more objects
    to fit and plan around, more bodies in the physics). Fitting ``wall ~ n ** b`` to the
    scenes that cleared their bin in four runs of ``eval pick`` on its default scenes (2-core
    machine, 2026-12-20/21) gave b = 1.6, 1.7, 1.9 and 2.0; in proportion to n, the 14- and
    12-object scenes ran out of their shares with objects left while the 8-object ones used a
    fifth to a half of theirs. Time a scene leaves unused goes to the later ones.
    """
    weights = [max(1, n) ** SHARE_EXPONENT for n in objects_left]
    return max(0.0, left_s) * weights[0] / sum(weights)


def run_evaluation(
    opts: EvalOptions,
    out_dir: Path,
    root: Path,
    progress: Callable[[str], None] = lambda s: print(s, file=sys.stderr, flush=True),
) -> dict[str, Any]:
    """Run every scene; returns the result object (also see :func:`write_json_atomic`)."""
    from rgbsq.graph import NodeGraph, NodeSpec, loopback_ros_env, reserve_domain_id

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    scenes_out, all_records = [], []
    aborted = None
    with reserve_domain_id() as domain:
        env = loopback_ros_env(domain)
        mode, note = resolve_mode(opts, env)
        progress(f"[eval] {note}")
        graph = NodeGraph(env, out_dir / "logs")
        try:
            graph.start(
                NodeSpec(
                    "rgbsq_sim_bridge",
                    "pybullet_bridge",
                    _params(root, "pybullet_bridge"),
                    opts.parameters_for(
                        "pybullet_bridge",
                        {
                            "depth_noise": opts.depth_noise,
                            "initial_object_count": 0,
                            "camera_rate_hz": 2.0,
                        },
                    ),
                )
            )
            if mode == "graph":
                graph.start(
                    NodeSpec(
                        "rgbsq_perception",
                        "depth_mask_node",
                        _params(root, "depth_mask_node"),
                        opts.parameters_for(
                            "depth_mask_node",
                            {"mask_backend": opts.masks, "depth_alignment": _alignment(opts)},
                        ),
                    )
                )
                graph.start(
                    NodeSpec(
                        "rgbsq_fitting",
                        "sq_fitting_node",
                        _params(root, "sq_fitting_node"),
                        fitting_node_parameters(opts),
                    )
                )
                graph.start(
                    NodeSpec(
                        "rgbsq_grasping",
                        "grasp_planner_node",
                        _params(root, "grasp_planner_node"),
                        opts.parameters_for("grasp_planner_node", {"planner": opts.planner}),
                    )
                )
            if mode == "graph":
                dead = _not_ready(graph, [e for _, e in GRAPH_NODES], NODE_READY_TIMEOUT_S)
                if dead:
                    if opts.mode == "graph":
                        raise ConfigError(f"graph nodes failed to start: {dead}")
                    graph.stop([e for _, e in GRAPH_NODES if e in graph.nodes])
                    mode = "oracle"
                    note = (
                        f"ORACLE PIPELINE (graph nodes failed to start: {dead}): grasps planned "
                        "on the simulator's TRUE superquadrics inside cell_controller; no "
                        "perception, no fitting; SQ metrics not measured"
                    )
                    progress(f"[eval] {note}")
            plan = scene_plan(opts)
            for k, (seed, n_objects) in enumerate(plan):
                left = opts.time_budget_s - (time.monotonic() - started)
                share = scene_share(left, [n for _, n in plan[k:]])
                progress(
                    f"[eval] scene {k + 1}/{len(plan)}: seed {seed}, {n_objects} objects, "
                    f"up to {share:.0f} s"
                )
                log = out_dir / f"scene_{k:02d}.jsonl"
                log.unlink(missing_ok=True)
                controller = graph.start(
                    NodeSpec(
                        "rgbsq_grasping",
                        "cell_controller",
                        _params(root, "cell_controller"),
                        opts.parameters_for(
                            "cell_controller",
                            {
                                "autostart": True,
                                "exit_when_done": True,
                                "reset_seed": seed,
                                "reset_object_set": opts.objects,
                                "reset_object_count": n_objects,
                                "log_file": str(log),
                                "planner_mode": "service" if mode == "graph" else "ground_truth",
                                "oracle_planner": opts.planner,
                                "max_attempts": opts.max_attempts,
                                "max_pushes_in_a_row": opts.max_pushes,
                                "max_rounds": 2 * opts.max_attempts + 10,
                                "snapshot_dir": str(out_dir / f"images_{k:02d}")
                                if opts.snapshot
                                else "",
                            },
                        ),
                        name=f"cell_controller_{k:02d}",
                    )
                )
                deadline = time.monotonic() + max(share, 30.0)
                seen = 0
                while controller.alive and time.monotonic() < deadline:
                    time.sleep(0.5)
                    text = log.read_text() if log.is_file() else ""
                    # only whole lines: the controller may be half-way through writing one
                    lines = text[: text.rfind("\n") + 1].splitlines()
                    for line in lines[seen:]:
                        r = json.loads(line)
                        if not r.get("summary"):
                            name = target_object_name(r.get("extra") or {})
                            name = f" [{name}]" if name else ""
                            progress(
                                f"[eval]   round {r['attempt']}: {r['outcome']}{name} "
                                f"{r['reason'][:80]}"
                            )
                    seen = len(lines)
                timed_out = controller.alive
                graph.stop([f"cell_controller_{k:02d}"])
                records = read_records(log) if log.is_file() else []
                summaries = (
                    [
                        json.loads(line)
                        for line in log.read_text().splitlines()
                        if '"summary"' in line
                    ]
                    if log.is_file()
                    else []
                )
                fig = scene_figures(records, summaries[-1] if summaries else None, n_objects)
                fig.update(seed=seed, timed_out=timed_out, log=str(log))
                if timed_out:  # stopped by us: its own last words are a shutdown error
                    fig["stop_reason"] = f"time share spent ({max(share, 30.0):.0f} s)"
                crash = None if timed_out else controller_crash(controller, bool(summaries))
                if crash:
                    fig["stop_reason"] = crash
                scenes_out.append(fig)
                all_records += records
                progress(
                    f"[eval] scene {k + 1}: GSR {fig['gsr']}, clearance {fig['clearance']}, "
                    f"{fig['stop_reason']}"
                )
                if crash and not records:  # died before its first pick: so would the next
                    aborted = f"scene {k + 1} of {len(plan)}: {crash}"
                    progress(f"[eval] stopped after {aborted}")
                    break
        finally:
            graph.stop()
    result = overall(scenes_out, all_records)
    left = [name for scene in scenes_out for name in scene.get("left_in_source_bin", [])]
    result.update(
        by_object=picks_by_object(all_records, left),
        by_source=picks_by_source(all_records),
        scenes=scenes_out,
        pipeline=mode,
        pipeline_note=note,
        aborted=aborted,
        options={
            **dataclasses.asdict(opts),
            "depth_alignment": _alignment(opts),
            "outlier_std_ratio": fitting_node_parameters(opts)["outlier_std_ratio"],
        },
        wall_s=time.monotonic() - started,
    )
    return result


def _alignment(opts: EvalOptions) -> str:
    """depth_mask_node's depth_alignment for the bridge's depth model."""
    from rgbsq.evaluation.rounds import depth_alignment_for

    return depth_alignment_for(opts.depth_noise)


def fitting_node_parameters(opts: EvalOptions) -> dict[str, Any]:
    """sq_fitting_node's parameters beyond its params file: the outlier removal for the
    bridge's depth model, the fitting method when one is named, then the run's ``--set``s."""
    from rgbsq.evaluation.rounds import outlier_std_ratio_for

    base: dict[str, Any] = {"outlier_std_ratio": outlier_std_ratio_for(opts.depth_noise)}
    if opts.fitting_method:
        base["method"] = opts.fitting_method
    return opts.parameters_for("sq_fitting_node", base)


def controller_crash(controller, finished: bool) -> str | None:
    """Why a scene's cell_controller process died before it wrote its summary line (exit
    code and last log line), or None when it finished, is still running or exited cleanly."""
    if finished or controller.alive or controller.process.returncode == 0:
        return None
    last = controller.log_tail(1).strip() or "(no output)"
    return f"cell_controller exited with code {controller.process.returncode}: {last}"


def _not_ready(graph, names: list[str], timeout_s: float) -> dict[str, str]:
    """Wait until every node of ``names`` has logged that it is ready (its services and
    topics are up: the fitting node loads its network first); {name: why} for those that
    exited meanwhile (their last log line) or were still not ready after ``timeout_s``.
    The first scene starts only then: a controller started earlier asked a graph whose
    fitting service did not exist yet, and spent three rounds of its scene on the error."""
    deadline = time.monotonic() + timeout_s
    while True:
        dead = {n: graph.nodes[n] for n in names if not graph.nodes[n].alive}
        if dead:
            return {n: (p.log_tail(1) or f"exit {p.process.returncode}") for n, p in dead.items()}
        waiting = [n for n in names if READY_MARK not in graph.nodes[n].logged_since_start()]
        if not waiting:
            return {}
        if time.monotonic() > deadline:
            return {n: f"not ready after {timeout_s:.0f} s" for n in waiting}
        time.sleep(0.5)


def write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, path)
