"""`rgbsq eval support --json`: what the support step does to the fitted SQs of seeded scenes."""

from __future__ import annotations

import json
import sys


def _run(args) -> int:
    from rgbsq.evaluation.support_eval import SupportEvalOptions, run_support_eval

    opts = SupportEvalOptions(
        scenes=args.scenes,
        seed=args.seed,
        min_objects=args.min_objects,
        max_objects=args.max_objects,
        depth_noise=args.depth_noise,
    )
    log = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
    out = run_support_eval(opts, log=log)
    summaries = {"support": out["summary"], "first_frame": out["first_frame"]["summary"]}
    print(json.dumps(out) if args.json else json.dumps(summaries, indent=1))
    return 0


def register(sub) -> None:
    from rgbsq.cli import eval_subparsers
    from rgbsq.evaluation.support_eval import DEPTH_NOISE

    p = eval_subparsers().add_parser(
        "support",
        help="first frames of seeded scenes: the SQs the support step stretches to what they "
        "rest on or trims to the floor, and their SQ errors before / after; and every SQ's "
        "errors as fitted and after support (first_frame)",
    )
    p.add_argument("--scenes", type=int, default=8)
    p.add_argument("--seed", type=int, default=0, help="seed of the first scene")
    p.add_argument("--min-objects", type=int, default=8)
    p.add_argument("--max-objects", type=int, default=15)
    p.add_argument("--depth-noise", choices=DEPTH_NOISE, default="ideal")
    p.add_argument("--quiet", action="store_true", help="no per-SQ lines on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_run)
