"""``rgbsq bench camera --json``: camera frames the bridge publishes vs. frames another process
receives whole (best effort), and the longest wait for a complete colour + depth frame."""

from __future__ import annotations

import argparse
import json


def _bench_camera(args: argparse.Namespace) -> int:
    from rgbsq.cli.pick import _root
    from rgbsq.errors import ConfigError
    from rgbsq.graph.camera_bench import run_camera_bench

    if args.duration <= 0 or args.rate <= 0 or args.objects < 0:
        raise ConfigError("--duration and --rate must be > 0 and --objects >= 0")
    result = run_camera_bench(
        _root() / "params" / "pybullet_bridge.yaml",
        duration_s=args.duration,
        rate_hz=args.rate,
        objects=args.objects,
        seed=args.seed,
        use_profile=not args.no_profile,
    )
    if args.json:
        print(json.dumps(result))
    else:
        print(f"frames published: {result['frames_published']}")
        for k, n in result["frames_received"].items():
            print(f"{k:11s} {n:4d} received ({100 * result['delivered_fraction'][k]:.0f} %)")
        gap = result["complete_interval_s"]
        waits = "n/a" if gap["max"] is None else f"{gap['mean']:.3f} / {gap['max']:.3f} s"
        print(f"complete colour+depth frames: {result['complete_frames']}, gap mean/max {waits}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from rgbsq.cli import bench_subparsers

    be = bench_subparsers().add_parser(
        "camera", help="camera frames delivered whole to another process (best effort)"
    )
    be.add_argument("--duration", type=float, default=20.0, help="listening time [s]")
    be.add_argument("--rate", type=float, default=5.0, help="bridge camera rate [Hz]")
    be.add_argument("--objects", type=int, default=14, help="objects in the bin")
    be.add_argument("--seed", type=int, default=0, help="scene seed")
    be.add_argument(
        "--no-profile",
        action="store_true",
        help="leave out our Fast DDS profile (rmw_fastrtps's defaults) to compare",
    )
    be.add_argument("--json", action="store_true", help="print one JSON object")
    be.set_defaults(func=_bench_camera)
