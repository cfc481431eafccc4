"""`rgbsq eval pick-physics --json`: ROS-free picks in PyBullet (GSR, clearance), planned on the
true SQs (oracle) or on the SQs of the in-process pipeline."""

from __future__ import annotations

import argparse
import json
import sys

from rgbsq.planners import PLANNER_KINDS


def _run(args) -> int:
    from rgbsq.evaluation.inprocess import PickPhysicsOptions, run_pick_physics

    opts = PickPhysicsOptions(
        scenes=args.scenes,
        seed=args.seed,
        objects=args.objects,
        min_objects=args.min_objects,
        max_objects=args.max_objects,
        planner=args.planner,
        max_attempts=args.max_attempts,
        max_pushes_in_a_row=args.max_pushes,
        perception=args.perception,
        depth_noise=args.depth_noise,
        masks=args.masks,
        fit_method=args.fit_method,
        only=tuple(args.only),
        finger_clearance=args.finger_clearance,
        cloud_fallback=args.cloud_fallback,
        unsegmented_obstacles=args.unsegmented_obstacles,
        fit_floor_weight=args.fit_floor_weight,
        fit_outlier_std_ratio=args.fit_outlier_std_ratio,
    )
    log = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    out = run_pick_physics(opts, log=log)
    if args.json:
        print(json.dumps(out))
    else:
        for s in out["scenes"]:
            print(
                f"seed {s['seed']}: {s['successes']}/{s['attempts']} picks, "
                f"{s['placed']}/{s['n_objects']} placed, {len(s['pushes'])} pushes"
            )
        print(f"GSR {out['gsr']}, clearance {out['clearance']}")
    return 0


def register(sub) -> None:
    from rgbsq.cli import eval_subparsers

    p = eval_subparsers().add_parser(
        "pick-physics",
        help="picks in the PyBullet cell without ROS, planned on the true SQs or the pipeline's",
    )
    p.add_argument("--scenes", type=int, default=8)
    p.add_argument("--seed", type=int, default=0, help="seed of the first scene")
    p.add_argument("--objects", default="builtin")
    p.add_argument(
        "--only", nargs="+", default=[], metavar="NAME",
        help="draw only these objects of the set (e.g. --only u_channel --min-objects 1 "
        "--max-objects 1: one U-channel alone per scene)",
    )  # fmt: skip
    p.add_argument(
        "--finger-clearance", type=float, default=None, metavar="M",
        help="the planner's finger clearance [m] (default its own, 4 mm; 0 = no widening)",
    )  # fmt: skip
    p.add_argument(
        "--cloud-fallback", action=argparse.BooleanOptionalAction, default=True,
        help="grasps read off the cloud for objects no SQ grasp serves whose fit is a plate on"
        " the floor (on by default)",
    )  # fmt: skip
    p.add_argument(
        "--unsegmented-obstacles", action=argparse.BooleanOptionalAction, default=True,
        help="with --perception pipeline: the bin content in no instance is an obstacle of the"
        " planning scene (on by default)",
    )  # fmt: skip
    p.add_argument(
        "--fit-floor-weight", type=float, default=0.0, metavar="W",
        help="with --perception pipeline: the fitter's floor term (0 = off, the fitting node's"
        " default; eval fit uses 2)",
    )  # fmt: skip
    p.add_argument(
        "--fit-outlier-std-ratio", type=float, default=None, metavar="R",
        help="with --perception pipeline: the fitter's statistical outlier removal (default: 2"
        " for --depth-noise mono, the fitting node's default; 5, eval fit's, otherwise)",
    )  # fmt: skip
    p.add_argument("--min-objects", type=int, default=8)
    p.add_argument("--max-objects", type=int, default=15)
    p.add_argument("--planner", choices=PLANNER_KINDS, default="sq")
    p.add_argument("--max-attempts", type=int, default=25, help="picks per scene")
    p.add_argument(
        "--max-pushes", type=int, default=3,
        help="wall pushes in a row when no grasp is left (0 = never push)",
    )  # fmt: skip
    p.add_argument(
        "--perception", choices=("oracle", "pipeline"), default="oracle",
        help="plan on the true SQs (oracle) or on the SQs the pipeline fits to the camera frame",
    )  # fmt: skip
    p.add_argument("--depth-noise", choices=("ideal", "tof", "mono"), default="ideal")
    p.add_argument("--masks", choices=("geometric", "ground_truth"), default="geometric")
    p.add_argument("--fit-method", default="full", help="pipeline mode: the fitting method")
    p.add_argument("--quiet", action="store_true", help="no per-pick lines on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_run)
