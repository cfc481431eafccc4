"""ROS-free pick evaluation in the PyBullet cell (grasp physics of the planned picks).

Per seeded scene: :class:`rgbsq.bridge.SimSession` → plan each round on the true SQs or on
the SQs the in-process pipeline fits (:mod:`rgbsq.evaluation.rounds`) →
:func:`rgbsq.cell.sequence.plan_pick` on the first reachable candidate → execute every step
through ``SimSession.execute_trajectory`` / ``command_gripper`` (the same calls the bridge's
action servers make). A pick succeeds when the target bin holds one more object than before.
Grasps hold by contact and friction only (see :mod:`rgbsq.sim.robot`).

Figures per scene: attempts, successes, GSR = successes / attempts, clearance = objects in the
target bin / objects in the source bin at the start. A failed pick records its step, the error
and the robot links touching something at that moment (body ids: 1 source bin, 2 target bin).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from rgbsq.cell.config import PickConfig
from rgbsq.cell.outcome import PLACEMENT_SETTLE_S, held_after_close, placed, read_until
from rgbsq.cell.retry import FailedGrasp, untried_first
from rgbsq.cell.sequence import (
    PickPlan,
    UnreachableGraspError,
    plan_move,
    plan_pick,
    plan_retreat_up,
)
from rgbsq.errors import ConfigError

if TYPE_CHECKING:
    from rgbsq.sim.objects import ObjectSpec


@dataclass(frozen=True)
class PickPhysicsOptions:
    """scenes, seed: scenes seed, seed + 1, …; min/max_objects: objects per scene (inclusive,
    drawn like ``rgbsq eval pick``); planner: sq | obb | centroid; max_attempts: picks per scene;
    max_consecutive_failures: stop a scene after this many failed rounds in a row;
    observed_clouds: give the planner the clouds the camera sees (ideal depth, true
    segmentation) besides the true SQs, so it sees what one SQ per object leaves out;
    max_pushes_in_a_row: when no grasp is left, up to this many wall pushes
    (:mod:`rgbsq.grasping.push`) in a row before the scene stops (0 = never push);
    perception: ``oracle`` (plan on the true SQs) or ``pipeline`` (plan on the SQs the RGB-SQ
    pipeline fits, :class:`rgbsq.evaluation.rounds.PipelineRounds`); depth_noise: the bridge's
    noise model (``ideal`` | ``tof`` | ``mono``); masks, fit_method: the pipeline's mask
    backend and fitting method; only: names of the set's objects the scenes draw from
    (``u_channel`` or ``builtin/u_channel``; empty = all), e.g. one object alone per scene
    over many seeds to find what a planner cannot pick; finger_clearance: the planner's
    ``finger_clearance`` [m] (None = its default, 0 = no widening of the openings);
    cloud_fallback: the SQ planner's fallback grasps read off the measured cloud (on);
    unsegmented_obstacles: with ``pipeline``, the bin content in no instance is an obstacle
    (on; :mod:`rgbsq.perception.unsegmented`); fit_floor_weight: with ``pipeline``, the
    fitter's floor term (:class:`rgbsq.evaluation.rounds.PipelineRounds`; 0: off, as the
    node's default); fit_outlier_std_ratio: with ``pipeline``, the fitter's statistical
    outlier removal (None: :func:`rgbsq.evaluation.rounds.outlier_std_ratio_for` the depth
    noise)."""

    scenes: int = 8
    seed: int = 0
    objects: str = "builtin"
    min_objects: int = 8
    max_objects: int = 15
    planner: str = "sq"
    max_attempts: int = 25
    max_consecutive_failures: int = 4
    observed_clouds: bool = True
    max_pushes_in_a_row: int = 3
    perception: str = "oracle"
    depth_noise: str = "ideal"
    masks: str = "geometric"
    fit_method: str = "full"
    only: tuple[str, ...] = ()
    finger_clearance: float | None = None
    cloud_fallback: bool = True
    unsegmented_obstacles: bool = True
    fit_floor_weight: float = 0.0
    fit_outlier_std_ratio: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "only", tuple(str(n) for n in self.only))
        from rgbsq.evaluation.rounds import PERCEPTION_MODES

        if self.perception not in PERCEPTION_MODES:
            raise ConfigError(
                f"perception must be one of {PERCEPTION_MODES}, got {self.perception!r}"
            )
        if self.scenes < 1 or not 1 <= self.min_objects <= self.max_objects <= 40:
            raise ConfigError(
                f"need scenes >= 1 and 1 <= min_objects <= max_objects <= 40, got "
                f"{self.scenes}, {self.min_objects}..{self.max_objects}"
            )
        if self.max_attempts < 1 or self.max_consecutive_failures < 1:
            raise ConfigError("max_attempts and max_consecutive_failures must be >= 1")
        if not 0 <= self.max_pushes_in_a_row <= 10:
            raise ConfigError(
                f"max_pushes_in_a_row must be in [0, 10], got {self.max_pushes_in_a_row}"
            )


@dataclass(frozen=True)
class PickAttempt:
    """One executed pick: target instance and name, grasp width [m], top-down score, outcome
    ("success" | "failed"), failing step and reason, gap after closing [m], robot links in
    contact when it failed ((link, body) pairs), robot seconds of motion; fit: the grasped
    SQ's errors against the object's true SQ (pipeline rounds only); timings_s: wall seconds of
    the round's perception, fitting and planning. instance is the true object's id (0 when the
    planned instance covers no true object); source: the grasp's origin ("sq", "cloud", ...,
    as :class:`rgbsq.grasping.types.GraspCandidate`)."""

    instance: int
    name: str
    width: float
    top_down: float
    outcome: str
    step: str = ""
    reason: str = ""
    gap_after_close: float | None = None
    contacts: tuple[tuple[str, str], ...] = ()
    motion_s: float = 0.0
    fit: dict[str, float] | None = None
    timings_s: dict[str, float] = field(default_factory=dict)
    source: str = "sq"


@dataclass(frozen=True)
class SceneResult:
    """Figures of one scene (see module docstring) and its attempts in order."""

    seed: int
    n_objects: int
    attempts: int
    successes: int
    placed: int
    stop_reason: str
    picks: tuple[PickAttempt, ...] = field(default_factory=tuple)
    wall_s: float = 0.0
    left: tuple[str, ...] = ()
    rejections: dict[str, int] = field(default_factory=dict)
    pushes: tuple[dict, ...] = ()

    @property
    def gsr(self) -> float | None:
        return self.successes / self.attempts if self.attempts else None

    @property
    def clearance(self) -> float:
        return self.placed / self.n_objects if self.n_objects else 0.0

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.update(gsr=self.gsr, clearance=self.clearance)
        return d


def scene_objects(opts: PickPhysicsOptions) -> str | list[ObjectSpec]:
    """The object set the scenes draw from: ``opts.objects``, or the specs of it named in
    ``opts.only`` (a name matches a spec's full name or the part after its last '/')."""
    if not opts.only:
        return opts.objects
    from rgbsq.sim.objects import get_object_set

    full = get_object_set(opts.objects)
    wanted = set(opts.only)
    picked = [k for k, name in enumerate(full.names) if {name, name.rsplit("/", 1)[-1]} & wanted]
    found = {full.names[k] for k in picked} | {full.names[k].rsplit("/", 1)[-1] for k in picked}
    unknown = sorted(wanted - found)
    if unknown:
        raise ConfigError(
            f"objects {unknown} are not in the set {full.name!r} (it has {', '.join(full.names)})"
        )
    return [full[k] for k in picked]


def scene_plan(opts: PickPhysicsOptions) -> list[tuple[int, int]]:
    """(seed, object count) per scene, the same draw as ``rgbsq eval pick``."""
    rng = np.random.default_rng(opts.seed)
    counts = rng.integers(opts.min_objects, opts.max_objects + 1, size=opts.scenes)
    return [(opts.seed + k, int(n)) for k, n in enumerate(counts)]


def _robot_contacts(session, target: int) -> tuple[tuple[str, str], ...]:
    """(robot link, what it touches) pairs now: "target", "source_bin", "target_bin",
    "table" or "object <id> <name>"."""
    cell = session.cell
    p, rb = cell.p, cell.robot.body_id
    out = set()
    with session._lock:
        bodies = {cell.body_id(i.id): i for i in cell.instances()}
        for c in p.getContactPoints(bodyA=rb, physicsClientId=cell.client):
            link = p.getJointInfo(rb, c[3], physicsClientId=cell.client)[12].decode()
            inst = bodies.get(int(c[2]))
            if inst is None:
                other = {0: "table", 1: "source_bin", 2: "target_bin"}.get(int(c[2]), str(c[2]))
            elif inst.id == target:
                other = "target"
            else:
                other = f"object {inst.id} {inst.spec_name}"
            out.add((link if c[3] >= 0 else "base_link", other))
    return tuple(sorted(out))


def _whereabouts(session, instance: int) -> str:
    """Where object ``instance`` is now, in words (for failure reasons)."""
    for i, _name, T, _sq, src, tgt in session.object_states():
        if i == instance:
            where = (
                "in the source bin" if src else "in the target bin" if tgt else "out of both bins"
            )
            return f"{where}, centre at {np.round(np.asarray(T)[:3, 3], 3).tolist()} m"
    return "unknown"


def _counts(session) -> tuple[int, int]:
    states = session.object_states()
    return sum(1 for s in states if s[4]), sum(1 for s in states if s[5])


def _run_arm(session, trajectory) -> tuple[int, str]:
    from rgbsq.bridge import validate_trajectory_goal
    from rgbsq.robot import ur5e

    goal = validate_trajectory_goal(
        list(ur5e.JOINT_NAMES),
        list(trajectory.times[1:]),
        trajectory.positions[1:].tolist(),
        trajectory.velocities[1:].tolist(),
        session.arm_positions(),
        start_tolerance_rad=0.2,
    )
    return session.execute_trajectory(goal)


def execute_plan(session, plan: PickPlan, cfg: PickConfig) -> tuple[str, str, str, float | None]:
    """Run the steps of ``plan``: (outcome, failing step, reason, gap after closing [m]).

    Like the cell controller: an arm move that starts away from where contact left the arm is
    replanned from the actual joints; closing on nothing ends the pick (open, lift)."""
    gap_close = None
    for step in plan.steps:
        if step.kind == "gripper":
            out = session.command_gripper(
                step.knuckle, speed_mps=cfg.grip_speed, force_n=cfg.grip_force
            )
            if step.name == "close":
                gap_close = out.gap_m
                held, gap = held_after_close(out.knuckle_rad, cfg.min_held_gap)
                if not held:
                    return "failed", "close", f"nothing held (gap {gap * 1e3:.1f} mm)", gap
            continue
        traj = step.trajectory
        q_now = session.arm_positions()
        if np.max(np.abs(q_now - traj.positions[0])) > 0.02:
            traj = plan_move(q_now, traj.positions[-1], cfg)
        code, message = _run_arm(session, traj)
        if code != 0:
            return "failed", step.name, f"code {code}: {message}", gap_close
        if step.name == "lift":
            _, q, _ = session.joint_state()
            held, gap = held_after_close(float(q[-1]), cfg.min_held_gap)
            if not held:
                return "failed", "lift", f"slipped during the lift (gap {gap * 1e3:.1f} mm)", gap
    return "success", "", "", gap_close


def _recover(session, cfg: PickConfig) -> None:
    """After a failed pick: open the gripper and go home (straight up first when possible)."""
    session.command_gripper(0.0, speed_mps=cfg.grip_speed, force_n=cfg.grip_force)
    retreat = plan_retreat_up(session.arm_positions(), session.config.cell, cfg)
    if retreat is not None:
        _run_arm(session, retreat)
    code, _ = _run_arm(session, plan_move(session.arm_positions(), np.array(cfg.home), cfg))
    if code != 0:  # blocked: the evaluation (not the robot) puts the arm back home
        with session._lock:
            session.cell.robot.reset_joints(np.array(cfg.home))
            session._hold_q = np.array(cfg.home)


def _push_once(session, objects, q, cfg: PickConfig, earlier: list) -> dict | None:
    """Plan and run the first reachable wall push on the round's scene ``objects``, pushes that
    repeat one of ``earlier`` (this streak's, appended to) last; its summary, or None."""
    from rgbsq.cell.oracle import source_bin_geometry
    from rgbsq.cell.push_motion import plan_push_motion
    from rgbsq.grasping.push import fresh_pushes_first, push_candidates, push_summary

    cell = session.config.cell
    candidates = push_candidates(list(objects), source_bin_geometry(cell))
    for push in fresh_pushes_first(candidates, earlier):
        try:
            plan = plan_push_motion(push, q, cell, cfg)
        except UnreachableGraspError:
            continue
        earlier.append(push)
        outcome, step, reason, _ = execute_plan(session, plan, cfg)
        if outcome != "success":
            _recover(session, cfg)
        return {**push_summary(push), "outcome": outcome, "step": step, "reason": reason}
    return None


def run_scene(
    session,
    seed: int,
    n_objects: int,
    rounds: Callable,
    opts: PickPhysicsOptions,
    cfg: PickConfig,
    log: Callable[[str], None] | None = None,
) -> SceneResult:
    """Clear one seeded scene, each round planned by ``rounds`` (an
    :class:`rgbsq.evaluation.rounds.OracleRounds` or ``PipelineRounds``); a
    :class:`SceneResult`."""
    from rgbsq.evaluation.rounds import score_fit

    t0 = time.perf_counter()
    session.reset_scene(seed, scene_objects(opts), n_objects)
    start_source, start_target = _counts(session)
    picks: list[PickAttempt] = []
    pushes: list[dict] = []
    pushes_in_a_row, streak_pushes = 0, []
    failed: list[FailedGrasp] = []  # failed grasps since the last success (tried last)
    failures, stop, rejections = 0, "max_attempts", {}
    while len(picks) < opts.max_attempts:
        states = session.object_states()
        gt = {i: sq for (i, _name, _T, sq, src, _tgt) in states if src}
        names = {i: name for (i, name, *_rest) in states}
        if not gt:
            stop = "bin clear"
            break
        q = session.arm_positions()
        round_plan = rounds(session, q)
        result = round_plan.result
        plan, chosen = None, None
        ranked = list(result.ranked)
        ranked = [ranked[i] for i in untried_first([c.T_world_tcp for c in ranked], failed)]
        for c in ranked:
            try:
                plan = plan_pick(
                    c.T_world_tcp,
                    c.opening,
                    q,
                    session.config.cell,
                    cfg,
                    place_slot=sum(a.outcome == "success" for a in picks),
                )
                chosen = c
                break
            except UnreachableGraspError:
                continue
        if plan is None:
            if pushes_in_a_row < opts.max_pushes_in_a_row:
                push = _push_once(session, round_plan.objects, q, cfg, streak_pushes)
                if push is not None:
                    true_id = round_plan.truth_of.get(int(push["instance"]), 0)
                    push["true_instance"] = true_id
                    push["after"] = _whereabouts(session, true_id)
                    pushes.append(push)
                    pushes_in_a_row += 1
                    if log is not None:
                        log(f"  seed {seed} push: {names.get(true_id)} {push}")
                    continue
            stop = "no grasp" if not result.ranked else "all grasps unreachable"
            rejections = {k: v for k, v in result.rejections.items() if v}
            break
        pushes_in_a_row, streak_pushes = 0, []
        true_id = round_plan.truth_of.get(int(chosen.instance_id), 0)
        before = _counts(session)[1]
        outcome, step, reason, gap = execute_plan(session, plan, cfg)
        contacts = _robot_contacts(session, true_id) if outcome != "success" else ()
        if outcome == "success":
            after = read_until(
                lambda: _counts(session)[1],
                lambda n, b=before: placed(b, n),
                PLACEMENT_SETTLE_S,
            )
        if outcome == "success" and not placed(before, after):
            outcome, step = "failed", "place"
            reason = (
                f"no new object in the target bin (the target is {_whereabouts(session, true_id)})"
            )
        if outcome != "success":
            _recover(session, cfg)
            failed.append(FailedGrasp.from_tcp(chosen.T_world_tcp))
        else:
            failed = []
        attempt = PickAttempt(
            true_id,
            names.get(true_id, "no true object"),
            float(chosen.width),
            float(chosen.top_down),
            outcome,
            step,
            reason,
            gap,
            contacts,
            plan.motion_s,
            score_fit(round_plan, int(chosen.instance_id), gt),
            round_plan.timings_s,
            chosen.source,
        )
        picks.append(attempt)
        if log is not None:
            fit = attempt.fit
            fit_text = (
                f" fit mRE {fit['mre_deg']:.1f} mTE {fit['mte_mm']:.1f} mCD {fit['mcd_mm2']:.0f}"
                if fit
                else ""
            )
            log(
                f"  seed {seed} pick {len(picks)}: {attempt.name} ({attempt.source}) "
                f"w={attempt.width * 1e3:.0f}mm "
                f"{outcome} {step} {reason} {contacts}{fit_text}"
            )
        failures = 0 if outcome == "success" else failures + 1
        if failures >= opts.max_consecutive_failures:
            stop = "consecutive failures"
            break
    _, end_target = _counts(session)
    left = tuple(name for (_i, name, _T, _sq, src, _tgt) in session.object_states() if src)
    return SceneResult(
        seed,
        start_source,
        len(picks),
        sum(p.outcome == "success" for p in picks),
        end_target - start_target,
        stop,
        tuple(picks),
        time.perf_counter() - t0,
        left,
        rejections,
        tuple(pushes),
    )


def run_pick_physics(
    opts: PickPhysicsOptions,
    cfg: PickConfig | None = None,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """All scenes of ``opts``: per-scene dicts and the totals (GSR, clearance)."""
    from rgbsq.bridge import SimSession, SimSessionConfig
    from rgbsq.cell.oracle import make_planner
    from rgbsq.evaluation.rounds import (
        OracleRounds,
        PipelineRounds,
        depth_alignment_for,
        outlier_std_ratio_for,
    )

    cfg = cfg or PickConfig()
    planner = make_planner(
        opts.planner,
        cfg.standoff,
        min(cfg.lift, 0.10),
        opts.finger_clearance,
        opts.cloud_fallback,
    )
    scenes = []
    # the ratio the fitter uses, echoed in the options (None: no fitter, oracle SQs)
    ratio = (
        outlier_std_ratio_for(opts.depth_noise, opts.fit_outlier_std_ratio)
        if opts.perception == "pipeline"
        else None
    )
    with SimSession(SimSessionConfig(depth_noise=opts.depth_noise)) as session:
        if opts.perception == "pipeline":
            rounds = PipelineRounds(
                planner,
                session.config.cell,
                opts.masks,
                opts.fit_method,
                depth_alignment=depth_alignment_for(opts.depth_noise),
                unsegmented_obstacles=opts.unsegmented_obstacles,
                fit_floor_weight=opts.fit_floor_weight,
                fit_outlier_std_ratio=ratio,
            )
        else:
            rounds = OracleRounds(planner, opts.observed_clouds)
        for seed, n in scene_plan(opts):
            res = run_scene(session, seed, n, rounds, opts, cfg, log)
            scenes.append(res)
            if log is not None:
                log(
                    f"scene seed {seed}: {res.successes}/{res.attempts} picks, "
                    f"{res.placed}/{res.n_objects} placed ({res.stop_reason}; left {res.left} "
                    f"{res.rejections})"
                )
    return {
        "mode": rounds.mode,
        "options": {**asdict(opts), "fit_outlier_std_ratio": ratio},
        "planner": opts.planner,
        "scenes": [s.to_dict() for s in scenes],
        **totals(scenes),
    }


def totals(scenes: list[SceneResult]) -> dict[str, Any]:
    """Run figures over ``scenes``: attempts, successes, GSR, and clearance pooled like
    ``eval pick`` (:func:`rgbsq.evaluation.metrics.overall`: objects placed over all scenes /
    objects of all scenes, not a mean of the scenes' ratios), and the mean fit error of the
    grasped objects."""
    attempts = sum(s.attempts for s in scenes)
    successes = sum(s.successes for s in scenes)
    placed = sum(s.placed for s in scenes)
    objects = sum(s.n_objects for s in scenes)
    fits = [p.fit for s in scenes for p in s.picks if p.fit]
    grasped_fit = {
        k: float(np.mean([f[k] for f in fits])) if fits else None
        for k in ("mre_deg", "mte_mm", "mcd_mm2")
    }
    return {
        "attempts": attempts,
        "successes": successes,
        "gsr": successes / attempts if attempts else None,
        "clearance": placed / objects if objects else 0.0,
        "placed": placed,
        "objects": objects,
        "grasped_fit": {**grasped_fit, "n": len(fits)},
    }
