"""``rgbsq eval push``: how far the wall push (:mod:`rgbsq.grasping.push`) moves its target.

Each seeded scene is dropped in the PyBullet cell; pushes are planned on the true SQs (the
camera-facing half of each surface as the cloud, as :mod:`rgbsq.cell.oracle` does), the wall /
neighbour pushes only (not the open nudges), at most ``pushes_per_scene`` of them, each from a
fresh copy of the scene. Per push: the target's horizontal displacement along the planned
direction (``along_m``; negative = moved against it), its height change after the press
(``sink_m``, the fingertips resting on it) and after the push (``dz_m``), how far it turned
(``turn_deg``), and how far the most-moved other object moved (``others_m``). No ROS.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from rgbsq.errors import ConfigError


@dataclasses.dataclass(frozen=True)
class PushEvalOptions:
    """scenes: number of scenes, seeds ``seed`` …; n_objects: objects dropped per scene;
    pushes_per_scene: wall / neighbour pushes measured per scene (most cramped first);
    press_depth: ``PushConfig.press_depth`` [m] (None = its default)."""

    scenes: int = 6
    seed: int = 0
    n_objects: int = 12
    pushes_per_scene: int = 3
    press_depth: float | None = None

    def __post_init__(self) -> None:
        for name in ("scenes", "n_objects", "pushes_per_scene"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ConfigError(f"PushEvalOptions.{name} must be an int >= 1, got {value!r}")


def _turn_deg(R0: np.ndarray, R1: np.ndarray) -> float:
    cos = (np.trace(R0.T @ R1) - 1.0) / 2.0
    return math.degrees(math.acos(float(np.clip(cos, -1.0, 1.0))))


def run_push_eval(
    opts: PushEvalOptions, log: Callable[[str], None] | None = None
) -> dict[str, Any]:
    """Measure the pushes; {"options", "pushes": [row, …], "summary"} (lengths in m)."""
    from rgbsq.bridge import SimSession, SimSessionConfig
    from rgbsq.cell import PickConfig
    from rgbsq.cell.oracle import ground_truth_objects, source_bin_geometry
    from rgbsq.cell.push_motion import plan_push_motion
    from rgbsq.cell.sequence import UnreachableGraspError
    from rgbsq.evaluation.inprocess import execute_plan
    from rgbsq.grasping.push import PushConfig, push_candidates

    push_cfg = (
        PushConfig() if opts.press_depth is None else PushConfig(press_depth=opts.press_depth)
    )
    pick_cfg = PickConfig()
    rows: list[dict[str, Any]] = []
    with SimSession(SimSessionConfig()) as session:
        cell = session.config.cell
        bin_geometry = source_bin_geometry(cell)

        def truth():
            with session._lock:
                return session.cell.gt_superquadrics_world()

        for seed in range(opts.seed, opts.seed + opts.scenes):
            session.reset_scene(seed, "builtin", opts.n_objects)
            objects = ground_truth_objects(truth(), cell)
            pushes = [
                p
                for p in push_candidates(objects, bin_geometry, config=push_cfg)
                if p.walls != ("open",)
            ][: opts.pushes_per_scene]
            for k, push in enumerate(pushes):
                if k:
                    session.reset_scene(seed, "builtin", opts.n_objects)
                try:
                    plan = plan_push_motion(push, session.arm_positions(), cell, pick_cfg)
                except UnreachableGraspError:
                    continue
                cut = 1 + next(i for i, s in enumerate(plan.steps) if s.name == "descend")
                before = truth()
                execute_plan(session, dataclasses.replace(plan, steps=plan.steps[:cut]), pick_cfg)
                pressed = truth()
                execute_plan(session, dataclasses.replace(plan, steps=plan.steps[cut:]), pick_cfg)
                with session._lock:
                    session.cell.step(120)  # let it come to rest
                after = truth()
                i = push.instance_id
                if i not in after:
                    continue
                moved = np.subtract(after[i].translation, before[i].translation)
                others = [
                    float(np.linalg.norm(np.subtract(after[j].translation, sq.translation)))
                    for j, sq in before.items()
                    if j != i and j in after
                ]
                rows.append(
                    {
                        "seed": seed,
                        "instance": int(i),
                        "distance_m": float(push.distance),
                        "along_m": float(moved[:2] @ push.direction[:2]),
                        "sink_m": float(pressed[i].translation[2] - before[i].translation[2]),
                        "dz_m": float(moved[2]),
                        "turn_deg": _turn_deg(before[i].rotation, after[i].rotation),
                        "others_m": max(others, default=0.0),
                    }
                )
                if log is not None:
                    r = rows[-1]
                    log(
                        f"seed {seed} object {i}: {1e3 * r['along_m']:+.1f} mm along "
                        f"{1e3 * r['distance_m']:.0f} mm, turned {r['turn_deg']:.0f} deg"
                    )
    return {
        "options": dataclasses.asdict(opts) | {"press_depth": push_cfg.press_depth},
        "pushes": rows,
        "summary": summarise(rows),
    }


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """n, median progress (along / distance), fraction moved against the push, fraction that
    turned over (> 45°), median sinking under the press [m]."""
    if not rows:
        return {"n": 0}
    progress = np.array([r["along_m"] / r["distance_m"] for r in rows])
    return {
        "n": len(rows),
        "median_progress": float(np.median(progress)),
        "fraction_backwards": float(np.mean(progress < 0.0)),
        "worst_backwards_m": float(min(0.0, min(r["along_m"] for r in rows))),
        "fraction_turned_over": float(np.mean([r["turn_deg"] > 45.0 for r in rows])),
        "median_sink_m": float(np.median([r["sink_m"] for r in rows])),
    }
