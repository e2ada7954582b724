"""Command line: ``python -m studies paper`` (also the console script ``flexlink-studies``)."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m studies",
        description="flexlink-mpc studies: reproduce the paper, measure model mismatch.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    paper = sub.add_parser(
        "paper",
        help="reproduce the paper's Table I and Figs. 4-8 on the reduced process and the FEM",
        description=(
            "Reproduce the paper: Table I, open-loop Figs. 4-5, MPC vs PI Figs. 6-8, on the "
            "paper's 4-mode process and on the FEM truth. Writes figures (PNG + CSV), "
            "summary.md/json and the Rerun recording paper.rrd."
        ),
    )
    paper.add_argument(
        "--out", type=Path, default=Path("results/paper"), help="output folder (results/paper)"
    )
    paper.add_argument(
        "--plant",
        choices=("fem", "reduced", "both"),
        default="both",
        help="which plant to run on (both)",
    )
    paper.add_argument(
        "--config", type=Path, default=None, help="rig TOML file (fields it omits: the paper's)"
    )
    paper.add_argument(
        "--duration",
        type=float,
        default=None,
        help="length of every run in s (default: 2 s open loop, 5 s closed loop)",
    )
    paper.add_argument("--spawn", action="store_true", help="open the Rerun viewer as well")
    paper.add_argument("--quiet", action="store_true", help="no progress output")
    return parser


def _paper(args: argparse.Namespace) -> int:
    from fem_plant.rig import RigSpec
    from studies.paper import PaperSetup, run_paper

    rig = RigSpec.from_toml(args.config) if args.config is not None else RigSpec.paper()
    extra = {}
    if args.duration is not None:
        extra = {"closed_loop_duration": args.duration, "open_loop_duration": args.duration}
    setup = PaperSetup(rig, **extra)
    plants = ("reduced", "fem") if args.plant == "both" else (args.plant,)
    if args.out.exists() and not args.out.is_dir():
        raise ValueError(f"--out {args.out} exists and is not a folder")
    summary = run_paper(setup, args.out, plants, quiet=args.quiet, spawn=args.spawn)
    if not args.quiet:
        errors = summary["errors"]
        for key, message in errors.items():
            print(f"warning: run {key} stopped early: {message}", file=sys.stderr)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 ok, 2 bad input, 1 failure)."""
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "paper":
            return _paper(args)
    except (ValueError, FileNotFoundError, IsADirectoryError, PermissionError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    parser.error(f"unknown command {args.command!r}")
    return 2
