"""`rgbsq eval missed`: what the unsegmented obstacles do when the masks miss an object.

On the first frame of each seeded scene, in process: each instance in turn is dropped from the
masks (its fit and cloud go, its pixels become unsegmented bin content, as if a mask backend had
not seen it), the planner plans with and without the unsegmented points as obstacles
(:mod:`rgbsq.perception.unsegmented`, :func:`rgbsq.grasping.planner.build_scene`), and the chosen
grasp (the gripper at its grasp pose, swept along its approach and lift) is checked against the
true SQ of the object that was dropped. The same frame with every mask kept gives the baseline
cost of the obstacles: chosen grasps that changed and candidates they rejected.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from rgbsq.evaluation.support_eval import SupportEvalOptions, first_frame_plan, first_frames

#: the options are those of ``eval support`` (scenes, seed, objects per scene, depth noise)
MissedEvalOptions = SupportEvalOptions


def _hits(result, check) -> bool | None:
    """Whether the best grasp of ``result`` touches anything in ``check``; None: no grasp."""
    g = result.best
    if g is None:
        return None
    own = f"obj/{g.instance_id}/"
    return bool(check.check(g.T_world_tcp, g.opening, width=g.width, touch=own, attached=own)
                .in_collision)  # fmt: skip


def run_missed_eval(
    opts: MissedEvalOptions, log: Callable[[str], None] | None = None
) -> dict[str, Any]:
    """``{"options", "cases": [row, …], "summary", "all_masks": [row per scene, …]}``.

    A case row: seed, dropped instance, its true object, and for ``without`` / ``with`` the
    obstacles whether the chosen grasp hits the dropped object (None: no grasp found).
    """
    from rgbsq.bridge import SimSession, SimSessionConfig
    from rgbsq.cell.oracle import make_planner, source_bin_geometry
    from rgbsq.evaluation.rounds import PipelineRounds, depth_alignment_for, outlier_std_ratio_for
    from rgbsq.geometry import transform_points
    from rgbsq.grasping.planning_scene import PlanningScene
    from rgbsq.grasping.scene_assembly import planning_inputs
    from rgbsq.perception.camera import CameraIntrinsics
    from rgbsq.perception.unsegmented import unsegmented_points

    plan = first_frame_plan(opts)
    cases: list[dict[str, Any]] = []
    all_masks: list[dict[str, Any]] = []
    with SimSession(SimSessionConfig(depth_noise=opts.depth_noise)) as session:
        cell = session.config.cell
        planner = make_planner("sq")
        cfg = planner.config
        rounds = PipelineRounds(
            planner,
            cell,
            depth_alignment=depth_alignment_for(opts.depth_noise),
            fit_outlier_std_ratio=outlier_std_ratio_for(opts.depth_noise),
        )
        floor_z = float(cell.source_bin.T_world_bin[2, 3])
        T_world_base = np.asarray(cell.T_world_base, dtype=float)
        bin_geometry = source_bin_geometry(cell)
        for seed, truth, names, frame in first_frames(session, rounds, plan):
            seen, camera_frame = rounds.last_perception, rounds.last_frame
            h, w = camera_frame.depth.shape
            K = np.asarray(camera_frame.K, dtype=float)
            intrinsics = CameraIntrinsics(K[0, 0], K[1, 1], K[0, 2], K[1, 2], w, h)
            T_world_camera = np.asarray(camera_frame.T_world_camera, dtype=float)
            q = session.arm_positions()

            def plan_on(fits, counts, unsegmented, camera=frame.camera_position, q=q):
                scene = planning_inputs(fits, counts, camera, floor_z)
                return planner.plan(
                    scene.objects,
                    T_world_base,
                    bin_geometry,
                    q_seed=q,
                    targets=scene.targets,
                    unsegmented=unsegmented,
                )

            plain = plan_on(frame.fits, frame.counts, None)
            guarded = plan_on(frame.fits, frame.counts, frame.unsegmented)
            same = (plain.best is None) == (guarded.best is None) and (
                plain.best is None or np.allclose(plain.best.T_world_tcp, guarded.best.T_world_tcp)
            )
            all_masks.append(
                {
                    "seed": seed,
                    "unsegmented_points": len(frame.unsegmented),
                    "best_changed": not same,
                    "rejected_unsegmented": guarded.rejections["collision_unsegmented"],
                }
            )
            ids = [c.instance_id for c in seen.clouds]
            for dropped in ids:
                true_id = frame.truth_of.get(dropped, 0)
                if true_id not in truth:
                    continue
                kept = [i for i in ids if i != dropped]
                loose = unsegmented_points(
                    seen.depth,
                    seen.instance_mask,
                    kept,
                    intrinsics,
                    T_world_camera,
                    rounds.perception.bin_geometry,
                    rounds.perception.unsegmented_config,
                )
                fits = [f for f in frame.fits if f[0] != dropped]
                counts = {i: c for i, c in frame.counts.items() if i != dropped}
                check = PlanningScene(
                    cfg.gripper,
                    standoff=cfg.standoff,
                    lift=cfg.lift,
                    lift_samples=cfg.lift_samples,
                )
                check.add_superquadric("missed", truth[true_id], cfg.sq_mesh_resolution)
                row = {
                    "seed": seed,
                    "dropped": int(dropped),
                    "object": names.get(true_id, ""),
                    "without": _hits(plan_on(fits, counts, None), check),
                    "with": _hits(
                        plan_on(fits, counts, transform_points(T_world_camera, loose)), check
                    ),
                }
                cases.append(row)
                if log is not None:
                    log(f"seed {seed} dropped #{dropped} {row['object']}: "
                        f"hit without {row['without']}, with {row['with']}")  # fmt: skip
    return {
        "options": dataclasses.asdict(opts),
        "cases": cases,
        "summary": summarise(cases, all_masks),
        "all_masks": all_masks,
    }


def summarise(cases: list[dict[str, Any]], all_masks: list[dict[str, Any]]) -> dict[str, Any]:
    """Counts over the cases (hits and no-grasp results, without / with the obstacles) and the
    all-masks frames (chosen grasps changed, candidates rejected)."""
    out: dict[str, Any] = {"cases": len(cases)}
    for side in ("without", "with"):
        out[f"hits_{side}"] = sum(r[side] is True for r in cases)
        out[f"no_grasp_{side}"] = sum(r[side] is None for r in cases)
    out["frames"] = len(all_masks)
    out["all_masks_best_changed"] = sum(r["best_changed"] for r in all_masks)
    out["all_masks_rejected_unsegmented"] = sum(r["rejected_unsegmented"] for r in all_masks)
    return out
