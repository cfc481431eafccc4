"""``rgbsq bench plan --json``: per-stage latency of the grasp planner on a 10-object scene."""

from __future__ import annotations

import argparse
import json


def _bench_plan(args: argparse.Namespace) -> int:
    import time

    import numpy as np

    from rgbsq.grasping import GraspPlanner
    from rgbsq.grasping.baselines import CentroidPlanner, OBBPlanner
    from rgbsq.grasping.demo_scene import demo_scene
    from rgbsq.grasping.scene_assembly import planning_inputs
    from rgbsq.sim.config import CellConfig

    planner = {"sq": GraspPlanner, "obb": OBBPlanner, "centroid": CentroidPlanner}[args.planner]()
    scenes = [demo_scene(args.objects, seed=s) for s in range(args.scenes)]
    camera = np.asarray(CellConfig().camera.position, dtype=float)
    planner.plan(scenes[0][0], scenes[0][2], scenes[0][1])  # warm-up (imports, caches)
    per_stage: dict[str, list[float]] = {}
    counts = {"n_candidates": [], "n_evaluated": [], "n_ranked": [], "found": []}
    t0 = time.perf_counter()
    for r in range(args.repeats):
        objects, bin_geometry, T_world_base = scenes[r % len(scenes)]
        # the planner node's scene assembly (parts, support, quality, targets), then the plan
        t = time.perf_counter()
        scene = planning_inputs(
            [(o.instance_id, o.sq, o.cloud) for o in objects],
            None,
            camera,
            float(bin_geometry.T_world_bin[2, 3]),
        )
        assembly_ms = 1e3 * (time.perf_counter() - t)
        res = planner.plan(scene.objects, T_world_base, bin_geometry)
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
        "objects": args.objects,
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
        "plan", help="grasp-planner latency per stage (10-object scene)"
    )
    be.add_argument("--planner", default="sq", choices=("sq", "obb", "centroid"))
    be.add_argument("--objects", type=int, default=10, help="objects in the synthetic bin (1-12)")
    be.add_argument("--scenes", type=int, default=5, help="distinct seeded scenes, cycled")
    be.add_argument("--repeats", type=int, default=30, help="timed plans")
    be.add_argument("--json", action="store_true", help="print one JSON object")
    be.set_defaults(func=_bench_plan)
