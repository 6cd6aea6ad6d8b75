"""Command line: ``python -m ltvgeo demo SYSTEM [--out DIR]``."""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m ltvgeo`` (and the ``ltvgeo`` script)."""
    from .demos import SYSTEMS

    parser = argparse.ArgumentParser(
        prog="python -m ltvgeo",
        description="Variation-based linearization, LQR and simulation on the "
                    "paper's systems.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser(
        "demo", help="full pipeline on a paper system: reference, linearization, "
                     "controllability, LQR, closed-loop simulation")
    demo.add_argument("system", choices=SYSTEMS)
    demo.add_argument("--out", default="results", help="output directory "
                      "(summary.json and PNG figures; default: results)")
    demo.add_argument("--fast", action="store_true",
                      help="short horizon and coarse step (smoke test)")
    demo.add_argument("--convention", choices=["consistent", "paper"],
                      default="consistent",
                      help="error map of the feedback (default: consistent)")
    demo.add_argument("--no-figures", action="store_true", help="skip the PNGs")
    args = parser.parse_args(argv)

    if args.command == "demo":
        from .demos import run_demo

        run_demo(args.system, args.out, fast=args.fast, convention=args.convention,
                 figures=not args.no_figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
