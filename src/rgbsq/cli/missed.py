"""`rgbsq eval missed --json`: chosen grasps against objects the masks miss, with and without
the unsegmented obstacles."""

from __future__ import annotations

import json
import sys


def _run(args) -> int:
    from rgbsq.evaluation.missed_eval import MissedEvalOptions, run_missed_eval

    opts = MissedEvalOptions(
        scenes=args.scenes,
        seed=args.seed,
        min_objects=args.min_objects,
        max_objects=args.max_objects,
        depth_noise=args.depth_noise,
    )
    log = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    out = run_missed_eval(opts, log=log)
    print(json.dumps(out) if args.json else json.dumps(out["summary"], indent=1))
    return 0


def register(sub) -> None:
    from rgbsq.cli import eval_subparsers
    from rgbsq.evaluation.support_eval import DEPTH_NOISE

    p = eval_subparsers().add_parser(
        "missed",
        help="first frames of seeded scenes: each instance in turn dropped from the masks; does "
        "the chosen grasp hit that object, without and with the unsegmented obstacles",
    )
    p.add_argument("--scenes", type=int, default=8)
    p.add_argument("--seed", type=int, default=0, help="seed of the first scene")
    p.add_argument("--min-objects", type=int, default=8)
    p.add_argument("--max-objects", type=int, default=15)
    p.add_argument("--depth-noise", choices=DEPTH_NOISE, default="ideal")
    p.add_argument("--quiet", action="store_true", help="no per-case lines on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_run)
