"""``rgbsq dataset generate``, ``rgbsq train``, ``rgbsq eval fit`` and ``rgbsq bench fit``.

Heavy modules (torch, open3d) are imported inside the command functions.
"""

from __future__ import annotations

import argparse
import json

DEFAULT_DATASET = "runs/fit_dataset"
DEFAULT_RUN = "runs/fit_train"
PLACEMENT_ARG = {
    "default": "stacked",
    "help": "synth clutter: 'stacked' (default), objects lowered onto the floor or each other "
    "without overlapping, or 'overlapping', placed ignoring each other so they interpenetrate "
    "(the data of the committed checkpoints)",
}


def _dataset_generate(args: argparse.Namespace) -> int:
    import time

    from rgbsq.fitting.dataset import DatasetConfig, generate

    cfg = DatasetConfig(
        source=args.source,
        object_set=args.object_set,
        n_train=args.n_train,
        n_test=args.n_test,
        pairs_per_shard=args.pairs_per_shard,
        n_points=args.n_points,
        seed=args.seed,
        placement=args.placement,
    )
    t0 = time.perf_counter()
    manifest = generate(args.out, cfg, workers=args.workers, progress=not args.json)
    wall = time.perf_counter() - t0
    counts: dict[str, int] = {}
    for info in manifest["shards"].values():
        counts[info["split"]] = counts.get(info["split"], 0) + info["n_pairs"]
    summary = {"out": args.out, "pairs": counts, "wall_s": round(wall, 1)}
    print(json.dumps(summary) if args.json else f"dataset {args.out}: {counts} in {wall:.0f} s")
    return 0


def _train(args: argparse.Namespace) -> int:
    from pathlib import Path

    from rgbsq.fitting.train import TrainConfig, export_model, train

    if args.export_to:
        result = export_model(Path(args.out) / "best.pt", args.export_to)
        print(json.dumps(result))
        return 0
    cfg = TrainConfig.from_args(args)
    result = train(cfg)
    print(json.dumps(result) if args.json else f"trained: {result}")
    return 0


def _eval_fit(args: argparse.Namespace) -> int:
    from rgbsq.fitting.evaluate import run_eval

    result = run_eval(
        checkpoint_dir=args.models,
        n_unseen=args.n_unseen,
        n_seen=args.n_seen,
        methods=args.methods.split(",") if args.methods else None,
        png=args.png,
        progress=not args.json,
        max_optim=args.max_optim,
        workers=args.workers,
        placement=args.placement,
        second_look_deg=args.second_look_deg,
        floor_weight=args.floor_weight,
        outlier_std_ratio=args.outlier_std_ratio,
    )
    print(json.dumps(result) if args.json else json.dumps(result, indent=1))
    return 0


def _bench_fit(args: argparse.Namespace) -> int:
    from rgbsq.fitting.bench import run_bench

    result = run_bench(
        n_scenes=args.n_scenes,
        checkpoint_dir=args.models,
        refine_workers=args.refine_workers,
        second_look_deg=args.second_look_deg,
    )
    print(json.dumps(result) if args.json else json.dumps(result, indent=1))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from rgbsq.cli import bench_subparsers, eval_subparsers

    ds = sub.add_parser("dataset", help="PCD-SQ training data")
    ds_sub = ds.add_subparsers(dest="dataset_command", metavar="ACTION")
    gen = ds_sub.add_parser("generate", help="generate (or resume) the sharded PCD-SQ dataset")
    gen.add_argument("--out", default=DEFAULT_DATASET)
    gen.add_argument("--source", default="synth", choices=("synth", "cell"))
    gen.add_argument("--object-set", default="builtin", help="cell source: object set name")
    gen.add_argument("--n-train", type=int, default=36000)
    gen.add_argument("--n-test", type=int, default=2000)
    gen.add_argument("--pairs-per-shard", type=int, default=500)
    gen.add_argument("--n-points", type=int, default=1024)
    gen.add_argument("--workers", type=int, default=2)
    gen.add_argument("--seed", type=int, default=0)
    gen.add_argument("--placement", **PLACEMENT_ARG)
    gen.add_argument("--json", action="store_true")
    gen.set_defaults(func=_dataset_generate)

    tr = sub.add_parser("train", help="train the SQ fitting network (CPU)")
    tr.add_argument("--data", default=DEFAULT_DATASET)
    tr.add_argument("--out", default=DEFAULT_RUN)
    tr.add_argument("--preset", default="cpu", choices=("paper", "cpu"))
    tr.add_argument("--ablation", default="full", choices=("full", "no_global", "no_local"))
    tr.add_argument("--steps", type=int, default=None)
    tr.add_argument("--batch-size", type=int, default=8)
    tr.add_argument("--lr", type=float, default=1e-3)
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--threads", type=int, default=2)
    tr.add_argument("--max-minutes", type=float, default=None)
    tr.add_argument("--init-from", default=None, help="warm-start weights from a checkpoint")
    tr.add_argument(
        "--export-to", default=None, help="do not train: export OUT/best.pt (float16) to this path"
    )
    tr.add_argument("--json", action="store_true")
    tr.set_defaults(func=_train)

    ev = eval_subparsers().add_parser("fit", help="SQ fitting accuracy on unseen/seen objects")
    ev.add_argument("--models", default=None, help="checkpoint dir (default: rgbsq/models)")
    ev.add_argument("--n-unseen", type=int, default=500)
    ev.add_argument("--n-seen", type=int, default=100)
    ev.add_argument("--max-optim", type=int, default=50, help="optim_only pairs per split")
    ev.add_argument("--methods", default=None, help="comma list (default: all)")
    ev.add_argument("--png", default="runs/eval_fit.png")
    ev.add_argument("--workers", type=int, default=2, help="parallel (method, split) jobs")
    ev.add_argument("--placement", **PLACEMENT_ARG)
    ev.add_argument(
        "--second-look-deg",
        type=float,
        default=0.0,
        help="the network methods' second look (FitterConfig.second_look_deg; 0: off)",
    )
    ev.add_argument(
        "--floor-weight",
        type=float,
        default=None,
        help="weight of the refinement's floor term, every method (FitterConfig.floor_weight; "
        "0: the fits ignore the floor)",
    )
    ev.add_argument(
        "--outlier-std-ratio",
        type=float,
        default=None,
        help="statistical outlier removal before fitting, every method "
        "(FitterConfig.outlier_std_ratio, default 5, for a depth sensor's clouds; 2: the "
        "fitting node's default, for a monocular depth estimate)",
    )
    ev.add_argument("--json", action="store_true")
    ev.set_defaults(func=_eval_fit)

    be = bench_subparsers().add_parser("fit", help="per-instance latency of fitting stages")
    be.add_argument("--models", default=None)
    be.add_argument("--n-scenes", type=int, default=5)
    be.add_argument("--json", action="store_true")
    be.add_argument(
        "--refine-workers",
        type=int,
        default=None,
        help="instances refined at once (default: FitterConfig.refine_workers; 1: one after "
        "the other)",
    )
    be.add_argument(
        "--second-look-deg",
        type=float,
        default=None,
        help="the full method's second look (default: FitterConfig.second_look_deg; 0: off)",
    )
    be.set_defaults(func=_bench_fit)
