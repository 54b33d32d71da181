"""The studies' command line, shared by ``python -m arm2.studies`` and ``orchestrate
study`` (light: the studies are imported when they run)."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The arguments, shared with ``orchestrate study``."""
    parser.add_argument("study", choices=("motion-time", "robustness", "all"))
    parser.add_argument("--out", type=Path, default=Path("docs/studies"),
                        help="pages and figures (default: docs/studies)")
    parser.add_argument("--work", type=Path, default=Path("build/studies"),
                        help="the sweeps' tables, resumed when run again "
                             "(default: build/studies)")
    parser.add_argument("--workers", type=int, help="LocalCluster processes (default: cores)")
    parser.add_argument("--scheduler", help="address of an existing dask scheduler")
    parser.add_argument("--samples", type=int, default=None,
                        help="bodies of the robustness study (default 200)")
    parser.add_argument("--seed", type=int, default=None, help="seed of the body sample")


def run(args: argparse.Namespace) -> int:
    """Run the chosen studies; print each page written."""
    from . import motion_time, robustness

    common = {"workers": args.workers, "scheduler": args.scheduler}
    if args.study in ("motion-time", "all"):
        print(f"study: {motion_time.run(args.out, args.work / 'motion-time', **common)}")
    if args.study in ("robustness", "all"):
        options = {"samples": args.samples or robustness.SAMPLES,
                   "seed": robustness.SEED if args.seed is None else args.seed}
        print(f"study: {robustness.run(args.out, args.work / 'robustness', **options, **common)}")
    return 0
