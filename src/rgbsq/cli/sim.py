"""``rgbsq sim render`` (PNG of a seeded packed scene) and ``rgbsq bench sim`` (JSON)."""

from __future__ import annotations

import argparse
import json


def _render(args: argparse.Namespace) -> int:
    from pathlib import Path

    import numpy as np

    from rgbsq.sim.cell import Cell
    from rgbsq.sim.config import CameraConfig, CellConfig
    from rgbsq.sim.depth_noise import apply_depth_noise
    from rgbsq.sim.images import depth_to_rgb, save_png, seg_to_rgb

    out = Path(args.out)
    with Cell(CellConfig(robot=args.robot)) as cell:
        scene = cell.reset_scene(args.seed, args.object_set, args.objects)
        frame = cell.render()
        depth = apply_depth_noise(args.noise, frame, args.seed)
        panel = np.hstack([frame.rgb, depth_to_rgb(depth), seg_to_rgb(frame.segmentation)])
        top = out / f"scene_{args.seed}_{args.noise}.png"
        save_png(top, panel)
        b = cell.config.source_bin
        cx, cy = b.centre
        side_cam = CameraConfig(
            position=(cx + 0.75, cy - 0.75, 0.55), look_at=(cx, cy, 0.05), up_hint=(0, 0, 1)
        )
        side = cell.render_from(side_cam)
        side_path = out / f"scene_{args.seed}_side.png"
        save_png(side_path, side.rgb)
    print(
        json.dumps(
            {
                "seed": args.seed,
                "objects_requested": args.objects,
                "objects_in_bin": len(scene.instances),
                "settled": scene.settled,
                "camera_png": str(top),
                "side_png": str(side_path),
                "instances": [i.spec_name for i in scene.instances],
            }
        )
    )
    return 0


def _bench(args: argparse.Namespace) -> int:
    from rgbsq.sim.bench import run_sim_bench

    seeds = tuple(range(args.seed, args.seed + args.n_seeds))
    result = run_sim_bench(
        n_objects=args.objects,
        seeds=seeds,
        robot=args.robot,
        solver_iterations=args.solver_iterations,
    )
    if args.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k}: {v}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from rgbsq.cli import bench_subparsers

    sim = sub.add_parser("sim", help="simulated bin-picking cell")
    sim_sub = sim.add_subparsers(dest="sim_command", metavar="COMMAND")
    r = sim_sub.add_parser("render", help="PNG of a seeded packed scene (camera + side view)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--objects", type=int, default=15, help="objects dropped into the bin")
    r.add_argument("--object-set", default="builtin",
                   help="builtin, random_urdfs, or a directory of .urdf/.obj files")  # fmt: skip
    r.add_argument("--noise", default="ideal", choices=["ideal", "tof", "mono"])
    r.add_argument("--robot", default="auto", choices=["auto", "on", "off"])
    r.add_argument("--out", required=True, help="output directory")
    r.set_defaults(func=_render)

    b = bench_subparsers().add_parser("sim", help="physics rate, render time, IK, planning")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.add_argument("--objects", type=int, default=15)
    b.add_argument("--seed", type=int, default=0, help="first scene seed")
    b.add_argument("--n-seeds", type=int, default=5, help="scenes measured (median)")
    b.add_argument("--robot", default="auto", choices=["auto", "on", "off"])
    b.add_argument(
        "--solver-iterations", type=int, default=None,
        help="override CellConfig.solver_iterations (to compare settings)",
    )  # fmt: skip
    b.set_defaults(func=_bench)
