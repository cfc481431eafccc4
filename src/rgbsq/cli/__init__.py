"""The ``rgbsq`` command line.

Each module in this package that defines ``register(subparsers)`` adds its own sub-commands
(``rgbsq sim …``, ``rgbsq bench …`` pieces, ``rgbsq train`` …), so areas never edit a shared file.
A sub-command sets ``func`` with ``parser.set_defaults(func=...)``; ``func(args)`` returns the exit
code. Benchmarks register under the shared ``bench`` group through :func:`bench_subparsers`.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

_BENCH: dict[str, argparse._SubParsersAction] = {}
_EVAL: dict[str, argparse._SubParsersAction] = {}


def bench_subparsers() -> argparse._SubParsersAction:
    """The ``rgbsq bench`` sub-command group (``rgbsq bench NAME --json``)."""
    return _BENCH["sub"]


def eval_subparsers() -> argparse._SubParsersAction:
    """The ``rgbsq eval`` sub-command group (``rgbsq eval NAME --json``)."""
    return _EVAL["sub"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rgbsq",
        description="RGB-SQ Grasp: superquadric bin picking from one RGB image (core tools).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    bench = sub.add_parser("bench", help="benchmarks, JSON out (--json)")
    _BENCH["sub"] = bench.add_subparsers(dest="bench_command", metavar="NAME")
    evaluation = sub.add_parser("eval", help="evaluations, JSON out (--json)")
    _EVAL["sub"] = evaluation.add_subparsers(dest="eval_command", metavar="NAME")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return 0 if args.command is None else 2
    from rgbsq.errors import ConfigError, MissingResourceError

    try:
        return int(func(args) or 0)
    except (ConfigError, MissingResourceError) as err:  # a user's mistake: say what, no traceback
        print(f"rgbsq {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
