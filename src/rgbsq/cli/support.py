"""First-frame evaluations of seeded scenes, in process:

- `rgbsq eval support --json`: what the support step does to the fitted SQs;
- `rgbsq eval missed --json`: chosen grasps against objects the masks miss, with and without
  the unsegmented obstacles.
"""

from __future__ import annotations

import json
import sys


def _options(args):
    from rgbsq.evaluation.support_eval import SupportEvalOptions

    return SupportEvalOptions(
        scenes=args.scenes,
        seed=args.seed,
        min_objects=args.min_objects,
        max_objects=args.max_objects,
        depth_noise=args.depth_noise,
        fit_floor_weight=args.fit_floor_weight,
        fit_outlier_std_ratio=args.fit_outlier_std_ratio,
    )


def _log(args):
    return None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))


def _run_support(args) -> int:
    from rgbsq.evaluation.support_eval import run_support_eval

    out = run_support_eval(_options(args), log=_log(args))
    summaries = {"support": out["summary"], "first_frame": out["first_frame"]["summary"]}
    print(json.dumps(out) if args.json else json.dumps(summaries, indent=1))
    return 0


def _run_missed(args) -> int:
    from rgbsq.evaluation.missed_eval import run_missed_eval

    out = run_missed_eval(_options(args), log=_log(args))
    print(json.dumps(out) if args.json else json.dumps(out["summary"], indent=1))
    return 0


def _add_scene_arguments(p) -> None:
    from rgbsq.evaluation.support_eval import DEPTH_NOISE

    p.add_argument("--scenes", type=int, default=8)
    p.add_argument("--seed", type=int, default=0, help="seed of the first scene")
    p.add_argument("--min-objects", type=int, default=8)
    p.add_argument("--max-objects", type=int, default=15)
    p.add_argument("--depth-noise", choices=DEPTH_NOISE, default="ideal")
    p.add_argument(
        "--fit-floor-weight",
        type=float,
        default=0.0,
        help="the fitter's floor term (0 = off, the fitting node's default; eval fit uses 2)",
    )
    p.add_argument(
        "--fit-outlier-std-ratio",
        type=float,
        default=None,
        metavar="R",
        help="the fitter's statistical outlier removal (default: 2 for --depth-noise mono, the "
        "fitting node's default; 5, eval fit's, otherwise)",
    )
    p.add_argument("--quiet", action="store_true", help="no per-row lines on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def register(sub) -> None:
    from rgbsq.cli import eval_subparsers

    p = eval_subparsers().add_parser(
        "support",
        help="first frames of seeded scenes: the SQs the support step stretches to what they "
        "rest on or trims to the floor, and their SQ errors before / after; and every SQ's "
        "errors as fitted and after support (first_frame)",
    )
    _add_scene_arguments(p)
    p.set_defaults(func=_run_support)
    p = eval_subparsers().add_parser(
        "missed",
        help="first frames of seeded scenes: each instance in turn dropped from the masks; does "
        "the chosen grasp hit that object, without and with the unsegmented obstacles",
    )
    _add_scene_arguments(p)
    p.set_defaults(func=_run_missed)
