"""Command line: ``python -m ltvgeo demo SYSTEM`` and ``python -m ltvgeo reproduce``.

``demo`` runs the whole pipeline on one of the paper's systems, prints one
line per stage as it runs and a summary table, and writes
``summary.json`` and PNG figures to ``DIR/SYSTEM/``
(:func:`ltvgeo.paper.run_demo`). ``reproduce`` writes the paper's figures
3–7 as PNG, ``reproduce.json`` and the table of outcomes
(:func:`ltvgeo.paper.reproduce`).

A bad ``--out`` (empty, an existing file, a path under a file, a directory
that cannot be written) is reported in one line on stderr with exit status
2 before anything is computed.
"""

from __future__ import annotations

import argparse
import os
import sys


def _parser(systems) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m ltvgeo",
        description="Variation-based linearization, LQR and simulation on the "
                    "paper's systems.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser(
        "demo", help="full pipeline on a paper system: reference, linearization, "
                     "controllability, LQR, closed-loop simulation")
    demo.add_argument("system", choices=systems)
    demo.add_argument("--out", default="results", help="parent output directory; "
                      "files go to OUT/SYSTEM/ (default: results)")
    demo.add_argument("--params", default=None, metavar="{lab,printed}",
                      help="plant parameter set: 'lab' (quadload default: m_L = "
                           "0.5 kg, the authors' lab code; all Table I trials "
                           "converge) or 'printed' (the paper's values where it "
                           "prints them, else ltvgeo's defaults, m_L = 0.087 kg)")
    demo.add_argument("--fast", action="store_true",
                      help="3 s horizon (smoke test)")
    demo.add_argument("--convention", choices=["consistent", "paper"],
                      default="consistent",
                      help="error map of the feedback (default: consistent)")
    demo.add_argument("--no-figures", action="store_true", help="skip the PNGs")
    rep = sub.add_parser(
        "reproduce", help="reproduce the paper's figures 3-7 (PNG, reproduce.json)")
    rep.add_argument("--out", default="reproduce", help="output directory "
                     "(default: reproduce)")
    rep.add_argument("--fast", action="store_true",
                     help="short horizons and coarse steps (smoke test)")
    return parser


def _fail(message: str) -> int:
    print(f"python -m ltvgeo: error: {message}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m ltvgeo`` (and the ``ltvgeo`` script).

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0, or 2 for a bad argument.
    """
    from .paper import PARAMETER_SETS, SYSTEMS
    from .paper.outdir import out_dir_problem

    args = _parser(SYSTEMS).parse_args(argv)
    if args.command == "demo" and args.params is not None \
            and args.params not in PARAMETER_SETS[args.system]:
        return _fail(f"--params: {args.system} has the parameter sets "
                     f"{sorted(PARAMETER_SETS[args.system])}, got {args.params!r}")
    out = os.fspath(args.out)
    problem = out_dir_problem(out)
    if not problem and args.command == "demo":  # the run writes to OUT/SYSTEM
        problem = out_dir_problem(os.path.join(out, args.system))
    if problem:
        return _fail(f"--out: {problem}")
    if args.command == "reproduce":
        from .paper import reproduce

        reproduce(args.out, fast=True if args.fast else None)
        return 0
    from .paper import run_demo

    run_demo(args.system, args.out, params=args.params, fast=args.fast,
             convention=args.convention, figures=not args.no_figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
