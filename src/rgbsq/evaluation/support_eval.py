"""``rgbsq eval support``: what the support step does to the fitted SQs, against the truth.

The support step (:func:`rgbsq.grasping.support.rest_on_support`, the planner node's
``rest_on_support``) stretches an SQ seen only from above down to what it rests on and trims one
that sinks into the bin floor back to it. Each seeded scene (drawn as ``rgbsq eval pick``
draws them) is dropped in the PyBullet cell; its first camera frame goes through the in-process
perception and fitting (:meth:`rgbsq.evaluation.rounds.PipelineRounds.fit_frame`, the graph's
defaults), parts are joined as the planner node joins them, and the support step runs. Per SQ
it changed: the object it shows, ``stretched`` or ``trimmed``, the height added (negative when
trimmed) and the SQ errors (mRE, mTE, mCD) against that object's true SQ before and after.
Besides, ``first_frame`` scores every SQ that shows a known object, changed or not: its errors
as fitted and after the support step, so a change to perception or fitting can be read on the
cell's own scenes, as the planner sees them. No ROS, no robot motion.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from rgbsq.errors import ConfigError

DEPTH_NOISE = ("ideal", "tof", "mono")
ERROR_KEYS = ("mre_deg", "mte_mm", "mcd_mm2")


@dataclasses.dataclass(frozen=True)
class SupportEvalOptions:
    """scenes: number of scenes, seeds ``seed`` …; min/max_objects: objects per scene
    (inclusive, drawn like ``rgbsq eval pick``); depth_noise: the bridge's depth model."""

    scenes: int = 8
    seed: int = 0
    min_objects: int = 8
    max_objects: int = 15
    depth_noise: str = "ideal"
    fit_floor_weight: float = 0.0  # the fitter's floor term (PipelineRounds; 0: off)
    fit_outlier_std_ratio: float | None = None  # its outlier removal (None: per depth noise)

    def __post_init__(self) -> None:
        for name in ("scenes", "min_objects", "max_objects"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ConfigError(f"SupportEvalOptions.{name} must be an int >= 1, got {value!r}")
        if self.max_objects < self.min_objects:
            raise ConfigError(
                f"SupportEvalOptions.max_objects ({self.max_objects}) < min_objects "
                f"({self.min_objects})"
            )
        if self.depth_noise not in DEPTH_NOISE:
            raise ConfigError(
                f"SupportEvalOptions.depth_noise must be one of {DEPTH_NOISE}, "
                f"got {self.depth_noise!r}"
            )


def scored_rows(
    fits: Sequence[tuple[int, Any, np.ndarray]],
    supported: Sequence[Any],
    truth_of: dict[int, int],
    truth_sqs: dict[int, Any],
    names: dict[int, str],
) -> list[dict[str, Any]]:
    """One row per SQ of ``fits`` that shows a known object (``truth_of`` maps the instance
    to a key of ``truth_sqs``), changed by the support step or not: instance, object name,
    ``fitted`` and ``supported`` SQ errors (dicts of mre_deg, mte_mm, mcd_mm2)."""
    from rgbsq.metrics import sq_errors

    rows = []
    for (instance, sq, _cloud), out in zip(fits, supported, strict=True):
        true_id = truth_of.get(int(instance), 0)
        if true_id not in truth_sqs:
            continue
        rows.append(
            {
                "instance": int(instance),
                "object": names.get(true_id),
                "fitted": sq_errors(sq, truth_sqs[true_id]).to_dict(),
                "supported": sq_errors(out.sq, truth_sqs[true_id]).to_dict(),
            }
        )
    return rows


def changed_rows(
    fits: Sequence[tuple[int, Any, np.ndarray]],
    supported: Sequence[Any],
    truth_of: dict[int, int],
    names: dict[int, str],
    scored: Sequence[dict[str, Any]],
) -> list[dict[str, Any]]:
    """One row per SQ of ``fits`` (instance id, SQ, cloud) that ``supported`` (the
    :class:`rgbsq.grasping.support.SupportedSQ` of each, same order) changed: instance,
    object name (None when it shows no true object), kind (``stretched`` / ``trimmed``),
    ``added_mm`` and, when the object is known, ``before`` / ``after`` SQ errors: the
    ``fitted`` / ``supported`` errors of its row in ``scored`` (:func:`scored_rows` of the
    same SQs), not computed again."""
    errors = {r["instance"]: r for r in scored}
    rows = []
    for (instance, _sq, _cloud), out in zip(fits, supported, strict=True):
        if out.added == 0.0:
            continue
        row: dict[str, Any] = {
            "instance": int(instance),
            "object": names.get(truth_of.get(int(instance), 0)),
            "kind": "stretched" if out.added > 0.0 else "trimmed",
            "added_mm": round(1e3 * float(out.added), 1),
        }
        if int(instance) in errors:
            row["before"] = errors[int(instance)]["fitted"]
            row["after"] = errors[int(instance)]["supported"]
        rows.append(row)
    return rows


def summarise_scored(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """``n`` and, per stage (``fitted``, ``supported``), the mean and the median of each SQ
    error over ``rows`` (:func:`scored_rows`)."""
    out: dict[str, Any] = {"n": len(rows)}
    if rows:
        for when in ("fitted", "supported"):
            values = {k: [r[when][k] for r in rows] for k in ERROR_KEYS}
            out[when] = {k: round(float(np.mean(v)), 3) for k, v in values.items()}
            out[when].update(
                {f"median_{k}": round(float(np.median(v)), 3) for k, v in values.items()}
            )
    return out


def summarise(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per kind: ``n`` changed SQs, ``n_scored`` of them showing a known object, the mean SQ
    errors before and after over those, and ``n_better`` / ``n_worse`` by mCD."""
    out: dict[str, Any] = {}
    for kind in ("stretched", "trimmed"):
        mine = [r for r in rows if r["kind"] == kind]
        scored = [r for r in mine if "before" in r]
        entry: dict[str, Any] = {"n": len(mine), "n_scored": len(scored)}
        if scored:
            for when in ("before", "after"):
                entry[when] = {
                    k: round(float(np.mean([r[when][k] for r in scored])), 3) for k in ERROR_KEYS
                }
            better = [r["after"]["mcd_mm2"] < r["before"]["mcd_mm2"] for r in scored]
            entry["n_better"] = int(sum(better))
            entry["n_worse"] = len(scored) - int(sum(better))
        out[kind] = entry
    return out


def first_frame_plan(opts: SupportEvalOptions) -> list[tuple[int, int]]:
    """(seed, objects) of each scene of ``opts``, drawn like ``rgbsq eval pick``'s."""
    from rgbsq.evaluation.inprocess import PickPhysicsOptions, scene_plan

    return scene_plan(
        PickPhysicsOptions(
            scenes=opts.scenes,
            seed=opts.seed,
            min_objects=opts.min_objects,
            max_objects=opts.max_objects,
        )
    )


def first_frames(session, rounds, plan: list[tuple[int, int]]):
    """Per scene of ``plan`` (:func:`first_frame_plan`): reset ``session`` to it and yield
    (seed, {object id: true SQ in the source bin}, {object id: name}, the first frame through
    ``rounds``' perception and fitting, :class:`rgbsq.evaluation.rounds.FittedFrame`)."""
    for seed, n_objects in plan:
        session.reset_scene(seed, "builtin", n_objects)
        states = session.object_states()
        truth = {i: sq for (i, _name, _T, sq, in_source, _tgt) in states if in_source}
        names = {i: name for (i, name, *_rest) in states}
        yield seed, truth, names, rounds.fit_frame(session)


def run_support_eval(
    opts: SupportEvalOptions, log: Callable[[str], None] | None = None
) -> dict[str, Any]:
    """Every scene of ``opts``; ``{"options", "changes": [row + seed, …], "summary",
    "first_frame": {"sqs": [scored row + seed, …], "summary"}}``."""
    from rgbsq.bridge import SimSession, SimSessionConfig
    from rgbsq.cell.oracle import make_planner
    from rgbsq.evaluation.rounds import PipelineRounds, depth_alignment_for, outlier_std_ratio_for
    from rgbsq.grasping.parts import absorb_parts
    from rgbsq.grasping.support import rest_on_support

    plan = first_frame_plan(opts)
    ratio = outlier_std_ratio_for(opts.depth_noise, opts.fit_outlier_std_ratio)  # echoed
    rows: list[dict[str, Any]] = []
    scored: list[dict[str, Any]] = []
    with SimSession(SimSessionConfig(depth_noise=opts.depth_noise)) as session:
        cell = session.config.cell
        floor_z = float(cell.source_bin.T_world_bin[2, 3])
        rounds = PipelineRounds(
            make_planner("sq"),
            cell,
            depth_alignment=depth_alignment_for(opts.depth_noise),
            fit_floor_weight=opts.fit_floor_weight,
            fit_outlier_std_ratio=ratio,
        )
        for seed, truth, names, frame in first_frames(session, rounds, plan):
            fits, _absorbed = absorb_parts(frame.fits, camera_position=frame.camera_position)
            supported = rest_on_support(fits, floor_z, frame.camera_position)
            scene_scored = scored_rows(fits, supported, frame.truth_of, truth, names)
            scene_rows = changed_rows(fits, supported, frame.truth_of, names, scene_scored)
            rows += [{"seed": seed, **r} for r in scene_rows]
            scored += [{"seed": seed, **r} for r in scene_scored]
            if log is not None:
                for r in scene_rows:
                    errors = (
                        f": mTE {r['before']['mte_mm']:.1f} -> {r['after']['mte_mm']:.1f} mm, "
                        f"mCD {r['before']['mcd_mm2']:.0f} -> {r['after']['mcd_mm2']:.0f} mm²"
                        if "before" in r
                        else ""
                    )
                    log(f"seed {seed} {r['object']}: {r['kind']} {r['added_mm']:+.1f} mm{errors}")
    return {
        "options": {**dataclasses.asdict(opts), "fit_outlier_std_ratio": ratio},
        "changes": rows,
        "summary": summarise(rows),
        "first_frame": {"sqs": scored, "summary": summarise_scored(scored)},
    }
