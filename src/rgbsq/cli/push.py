"""`rgbsq eval push --json`: how far wall pushes move their targets in the PyBullet cell."""

from __future__ import annotations

import json
import sys


def _run(args) -> int:
    from rgbsq.evaluation.push_eval import PushEvalOptions, run_push_eval

    opts = PushEvalOptions(
        scenes=args.scenes,
        seed=args.seed,
        n_objects=args.objects,
        pushes_per_scene=args.pushes,
        press_depth=args.press_depth,
    )
    log = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    out = run_push_eval(opts, log=log)
    if args.json:
        print(json.dumps(out))
    else:
        print(json.dumps(out["summary"], indent=1))
    return 0


def register(sub) -> None:
    from rgbsq.cli import eval_subparsers

    p = eval_subparsers().add_parser(
        "push", help="wall pushes on the true SQs in the PyBullet cell: how far each moved"
    )
    p.add_argument("--scenes", type=int, default=6)
    p.add_argument("--seed", type=int, default=0, help="seed of the first scene")
    p.add_argument("--objects", type=int, default=12, help="objects dropped per scene")
    p.add_argument("--pushes", type=int, default=3, help="pushes measured per scene")
    p.add_argument(
        "--press-depth", type=float, default=None, metavar="M",
        help="how far the fingertips press into the top [m] (default PushConfig's)",
    )  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no per-push lines on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_run)
