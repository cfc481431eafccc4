"""`rgbsq eval pick-physics --json`: ROS-free oracle picks in PyBullet (GSR, clearance)."""

from __future__ import annotations

import json
import sys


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
        "pick-physics", help="oracle-planned picks in the PyBullet cell, no ROS (GSR, clearance)"
    )
    p.add_argument("--scenes", type=int, default=8)
    p.add_argument("--seed", type=int, default=0, help="seed of the first scene")
    p.add_argument("--objects", default="builtin")
    p.add_argument("--min-objects", type=int, default=8)
    p.add_argument("--max-objects", type=int, default=15)
    p.add_argument("--planner", choices=("sq", "obb", "centroid"), default="sq")
    p.add_argument("--max-attempts", type=int, default=25, help="picks per scene")
    p.add_argument(
        "--max-pushes", type=int, default=2,
        help="wall pushes in a row when no grasp is left (0 = never push)",
    )  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no per-pick lines on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_run)
