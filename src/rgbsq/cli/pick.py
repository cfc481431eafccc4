"""`rgbsq eval pick --json` (bin clearing over seeded scenes) and `rgbsq demo --out runs/demo`."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from rgbsq.planners import PLANNER_KINDS


def _root() -> Path:
    here = Path(__file__).resolve().parents[3]
    return here if (here / "params").is_dir() else Path.cwd()


def _add_options(p: argparse.ArgumentParser, scenes: int) -> None:
    p.add_argument("--scenes", type=int, default=scenes, help="number of seeded scenes")
    p.add_argument("--seed", type=int, default=0, help="seed of the first scene")
    p.add_argument("--objects", default="builtin", help="builtin | random_urdfs | a folder")
    p.add_argument("--min-objects", type=int, default=8)
    p.add_argument("--max-objects", type=int, default=15)
    p.add_argument("--depth-noise", choices=("ideal", "tof", "mono"), default="ideal")
    p.add_argument("--masks", choices=("geometric", "ground_truth", "sam2"), default="geometric")
    p.add_argument("--planner", choices=PLANNER_KINDS, default="sq")
    p.add_argument(
        "--mode",
        choices=("auto", "graph", "oracle"),
        default="auto",
        help="graph: the full node graph; oracle: plan on the true SQs (labelled); "
        "auto: graph when all its nodes are installed",
    )
    p.add_argument(
        "--time-budget-s",
        type=float,
        default=1100.0,
        help="wall time for all scenes (shared by squared object count; time a scene leaves "
        "goes to the later ones)",
    )
    p.add_argument("--max-attempts", type=int, default=25, help="picks per scene")
    p.add_argument(
        "--max-pushes", type=int, default=3,
        help="pushes in a row when no grasp is left (0 = never push)",
    )  # fmt: skip
    p.add_argument(
        "--fitting-method",
        default="",
        help="sq_fitting_node method ('' = its default), "
        "e.g. optim_only when no trained checkpoint exists",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NODE.NAME=VALUE",
        help="override one parameter of params/NODE.yaml for this run (repeatable), e.g. "
        "grasp_planner_node.rest_on_support=false; recorded in the result's options",
    )


def _options(args, snapshot: bool):
    from rgbsq.evaluation import EvalOptions
    from rgbsq.evaluation.harness import parse_node_parameter

    return EvalOptions(
        scenes=args.scenes,
        seed=args.seed,
        objects=args.objects,
        min_objects=args.min_objects,
        max_objects=args.max_objects,
        depth_noise=args.depth_noise,
        masks=args.masks,
        planner=args.planner,
        mode=args.mode,
        time_budget_s=args.time_budget_s,
        max_attempts=args.max_attempts,
        max_pushes=args.max_pushes,
        snapshot=snapshot,
        fitting_method=args.fitting_method,
        node_parameters=tuple(parse_node_parameter(t, _root()) for t in args.set),
    )


def _eval(args) -> int:
    from rgbsq.evaluation import run_evaluation, write_json_atomic
    from rgbsq.evaluation.plots import summary_figure

    out = Path(args.out)
    work = out.parent / (out.stem + "_runs")
    result = run_evaluation(_options(args, snapshot=False), work, _root())
    write_json_atomic(out, result)
    summary_figure(result, out.with_suffix(".png"))
    print(f"[eval] results in {out}, plot {out.with_suffix('.png')}", file=sys.stderr)
    if args.json:
        print(json.dumps(result))
    else:
        print(json.dumps({k: v for k, v in result.items() if k != "scenes"}, indent=2))
    if result["aborted"]:
        print(f"[eval] stopped after {result['aborted']}", file=sys.stderr)
        return 1
    return 0


def _compare(args) -> int:
    from rgbsq.evaluation import write_json_atomic
    from rgbsq.evaluation.compare import (
        compare_methods,
        comparison_figure,
        load_results,
        parse_method,
    )

    try:
        methods = []
        for text in args.methods:
            name, paths = parse_method(text)
            methods.append((name, load_results(paths)))
        comparison = compare_methods(methods, draws=args.draws, seed=args.seed)
    except ValueError as err:
        print(f"[compare] {err}", file=sys.stderr)
        return 2
    out = Path(args.out)
    write_json_atomic(out, comparison)
    comparison_figure(comparison, out.with_suffix(".png"))
    print(f"[compare] results in {out}, plot {out.with_suffix('.png')}", file=sys.stderr)
    print(json.dumps(comparison) if args.json else json.dumps(comparison, indent=2))
    return 0


def _demo(args) -> int:
    from rgbsq.cell.attribution import target_object_name
    from rgbsq.cell.records import read_records
    from rgbsq.evaluation import run_evaluation, write_json_atomic
    from rgbsq.evaluation.plots import pick_figures, summary_figure
    from rgbsq.sim.config import CellConfig

    out = Path(args.out)
    result = run_evaluation(_options(args, snapshot=True), out, _root())
    if result["aborted"]:
        print(f"demo stopped after {result['aborted']}", file=sys.stderr)
        return 1
    print("=" * 78)
    print(f"PIPELINE: {result['pipeline_note']}")
    print("=" * 78)
    records = read_records(result["scenes"][0]["log"])
    for r in records:
        g = r.grasp.get("position")
        where = f" at {[round(v, 3) for v in g]}" if g else ""
        name = target_object_name(r.extra)
        name = f" ({name})" if name else ""
        source = r.grasp.get("source")
        where += f", {source} grasp" if source else ""
        t = r.timings
        wait = r.extra.get("plan_wait_s")
        waited = ""
        if wait is not None:  # how much of the plan the arm waited for (sent ahead or not)
            ahead = ", sent while placing" if r.extra.get("plan_sent_ahead") else ""
            waited = f", waited {wait:.2f} s{ahead}"
        print(
            f"round {r.attempt:2d}: {r.outcome:8s} object #{r.instance}{name}{where} "
            f"(perception {t['perception']:.2f} s, fitting {t['fitting']:.2f} s, "
            f"planning {t['planning']:.2f} s{waited}, motion {t['motion']:.2f} robot s) "
            f"{r.reason}"
        )
    paths = pick_figures(records, CellConfig(), out, result["pipeline_note"])
    write_json_atomic(out / "summary.json", result)
    summary_figure(result, out / "summary.png")
    keys = (
        "gsr",
        "clearance",
        "picks",
        "attempts",
        "objects",
        "placed",
        "mre_deg",
        "mte_mm",
        "mcd_mm2",
        "time_per_pick_s",
    )
    print("summary:", json.dumps({k: result[k] for k in keys}))
    print(f"wrote {len(paths)} pick images, summary.png and summary.json to {out}")
    print(f"PIPELINE: {result['pipeline']} (see above)")
    return 0


def register(sub) -> None:
    from rgbsq.cli import eval_subparsers

    p = eval_subparsers().add_parser("pick", help="clear seeded bins through the node graph")
    _add_options(p, scenes=8)
    p.add_argument("--out", default="runs/eval_pick.json", help="result JSON (written atomically)")
    p.add_argument("--json", action="store_true", help="print exactly one JSON object")
    p.set_defaults(func=_eval)
    c = eval_subparsers().add_parser(
        "compare",
        help="paired comparison of eval pick / pick-physics results on the same scenes "
        "(first = reference)",
    )
    c.add_argument(
        "methods",
        nargs="+",
        metavar="NAME=RUN.json[,RUN.json...]",
        help="a method and its eval pick or eval pick-physics results (several runs pool "
        "their scenes; scenes pair within one harness; the same scenes run again pair run "
        "by run, in the order given, and are drawn together); the first is the reference "
        "the others are compared with",
    )
    c.add_argument("--draws", type=int, default=10_000, help="bootstrap draws of the scenes")
    c.add_argument("--seed", type=int, default=0, help="seed of the bootstrap draws")
    c.add_argument("--out", default="runs/eval_compare.json", help="result JSON (atomic) + PNG")
    c.add_argument("--json", action="store_true", help="print exactly one JSON object")
    c.set_defaults(func=_compare)
    d = sub.add_parser("demo", help="one seeded scene end to end through the nodes, with PNGs")
    _add_options(d, scenes=1)
    d.set_defaults(min_objects=8, max_objects=8, time_budget_s=900.0)
    d.add_argument("--out", default="runs/demo")
    d.set_defaults(func=_demo)
