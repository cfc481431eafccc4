"""``rgbsq bench plan --json``: per-stage latency of the grasp planner.

``--scene cell`` (default) plans on what a pick sees: seeded scenes of the eval pick draw dropped
into the PyBullet cell, their first camera frame (ideal depth, geometric masks) through the
in-process perception and fitting. ``--scene demo`` uses the synthetic bin of
:func:`rgbsq.grasping.demo_scene.demo_scene` (no simulator; fewer, cleaner candidates).
Only the planning is timed: the planner node's scene assembly (parts, support, quality,
targets) and the plan (sampling, quality gate, ranking, cloud check, collision, IK).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass

import numpy as np

from rgbsq.planners import PLANNER_KINDS


@dataclass(frozen=True)
class PlanInput:
    """One scene as the planner node gets it.

    fits: [(instance_id, Superquadric in world, cloud (N, 3) world [m])];
    counts: {instance_id: (cloud points, mask area [px])} or None;
    camera: (3,) camera position in world [m]; q_seed: (6,) arm joints [rad] or None;
    unsegmented: (N, 3) world [m], the bin content in no instance, or None.
    """

    fits: list
    counts: dict | None
    camera: np.ndarray
    bin_geometry: object
    T_world_base: np.ndarray
    q_seed: np.ndarray | None
    unsegmented: np.ndarray | None = None


def _demo_inputs(n_objects: int, n_scenes: int) -> list[PlanInput]:
    from rgbsq.grasping.demo_scene import demo_scene
    from rgbsq.sim.config import CellConfig

    camera = np.asarray(CellConfig().camera.position, dtype=float)
    inputs = []
    for seed in range(n_scenes):
        objects, bin_geometry, T_world_base = demo_scene(n_objects, seed=seed)
        fits = [(o.instance_id, o.sq, o.cloud) for o in objects]
        inputs.append(PlanInput(fits, None, camera, bin_geometry, T_world_base, None))
    return inputs


def _cell_inputs(n_scenes: int, planner) -> list[PlanInput]:
    from rgbsq.bridge import SimSession, SimSessionConfig
    from rgbsq.cell.oracle import source_bin_geometry
    from rgbsq.evaluation.inprocess import PickPhysicsOptions, scene_plan
    from rgbsq.evaluation.rounds import PipelineRounds

    inputs = []
    with SimSession(SimSessionConfig(depth_noise="ideal")) as session:
        cell = session.config.cell
        rounds = PipelineRounds(planner, cell)
        for seed, n_objects in scene_plan(PickPhysicsOptions(scenes=n_scenes)):
            session.reset_scene(seed, "builtin", n_objects)
            frame = rounds.fit_frame(session)
            inputs.append(
                PlanInput(
                    frame.fits,
                    frame.counts,
                    np.asarray(frame.camera_position, dtype=float),
                    source_bin_geometry(cell),
                    np.asarray(cell.T_world_base, dtype=float),
                    session.arm_positions(),
                    frame.unsegmented,
                )
            )
    return inputs


def _bench_plan(args: argparse.Namespace) -> int:
    import time

    from rgbsq.cell.config import PickConfig
    from rgbsq.cell.oracle import make_planner
    from rgbsq.grasping.scene_assembly import planning_inputs

    pick = PickConfig()  # the planner the cell controller's evaluations use
    planner = make_planner(args.planner, pick.standoff, min(pick.lift, 0.10))
    if args.scene == "cell":
        inputs = _cell_inputs(args.scenes, planner)
    else:
        inputs = _demo_inputs(args.objects, args.scenes)

    def plan_once(x: PlanInput):
        t = time.perf_counter()
        scene = planning_inputs(
            x.fits, x.counts, x.camera, float(x.bin_geometry.T_world_bin[2, 3])
        )
        assembly_ms = 1e3 * (time.perf_counter() - t)
        res = planner.plan(
            scene.objects,
            x.T_world_base,
            x.bin_geometry,
            q_seed=x.q_seed,
            targets=scene.targets,
            unsegmented=x.unsegmented,
        )
        return assembly_ms, res

    plan_once(inputs[0])  # warm-up (imports, caches)
    per_stage: dict[str, list[float]] = {}
    counts = {"n_candidates": [], "n_evaluated": [], "n_ranked": [], "found": []}
    t0 = time.perf_counter()
    for r in range(args.repeats):
        assembly_ms, res = plan_once(inputs[r % len(inputs)])
        for k, v in {"assembly": assembly_ms, **res.timings_ms}.items():
            per_stage.setdefault(k, []).append(v)
        per_stage["total"][-1] += assembly_ms
        counts["n_candidates"].append(res.n_candidates)
        counts["n_evaluated"].append(res.n_evaluated)
        counts["n_ranked"].append(len(res.ranked))
        counts["found"].append(res.best is not None)
    total = per_stage.pop("total")
    out = {
        "planner": args.planner,
        "scene": args.scene,
        "objects": [len(x.fits) for x in inputs] if args.scene == "cell" else args.objects,
        "scenes": args.scenes,
        "repeats": args.repeats,
        "stages": {
            k: {
                "median_ms": round(float(np.median(v)), 3),
                "p95_ms": round(float(np.percentile(v, 95)), 3),
            }
            for k, v in per_stage.items()
        },
        "total_ms": round(float(np.median(total)), 3),
        "total_p95_ms": round(float(np.percentile(total, 95)), 3),
        "median_candidates": float(np.median(counts["n_candidates"])),
        "median_evaluated": float(np.median(counts["n_evaluated"])),
        "median_ranked": float(np.median(counts["n_ranked"])),
        "plans_with_grasp": int(np.sum(counts["found"])),
        "wall_s": round(time.perf_counter() - t0, 3),
    }
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out["stages"].items():
            print(f"{k:10s} median {v['median_ms']:8.2f} ms   p95 {v['p95_ms']:8.2f} ms")
        print(f"total      median {out['total_ms']:8.2f} ms   p95 {out['total_p95_ms']:8.2f} ms")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from rgbsq.cli import bench_subparsers

    be = bench_subparsers().add_parser(
        "plan", help="grasp-planner latency per stage on the cell's fitted scenes"
    )
    be.add_argument("--planner", default="sq", choices=PLANNER_KINDS)
    be.add_argument(
        "--scene",
        default="cell",
        choices=("cell", "demo"),
        help="cell: first frames of the eval pick scenes (8-15 objects), fitted in process; "
        "demo: the synthetic bin without the simulator",
    )
    be.add_argument(
        "--objects", type=int, default=10, help="demo: objects in the synthetic bin (1-12)"
    )
    be.add_argument("--scenes", type=int, default=5, help="distinct seeded scenes, cycled")
    be.add_argument("--repeats", type=int, default=30, help="timed plans")
    be.add_argument("--json", action="store_true", help="print one JSON object")
    be.set_defaults(func=_bench_plan)
