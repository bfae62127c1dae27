"""``dsclab paper``: the main job, the reproduction of the paper's Section IV.

Examples
--------
>>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest="command")
>>> str(add_parser(sub).parse_args([]).out)
'out/paper'
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .args import add_run_options, scenario_from_args, wants_progress

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    """Add this subcommand to the subparsers ``sub`` of ``dsclab``; returns its parser."""
    pap = sub.add_parser(
        "paper", help="reproduce the paper's Section IV (the main job)",
        description="Run the paper's scenario with and without disturbance, draw Fig. 2 and "
                    "Fig. 3 next to the digitized paper curves and write a comparison "
                    "(rms difference per panel).")
    add_run_options(pap)
    pap.add_argument("--out", type=Path, default=Path("out/paper"), metavar="DIR",
                     help="output directory")
    pap.add_argument("--jobs", type=_jobs, default=None, metavar="N",
                     help="worker processes running independent steps at the same time "
                          "(default: 2, or 1 on a single core; 1 runs the steps one after "
                          "the other)")
    return pap


def _jobs(text: str) -> int:
    """``--jobs``: a whole number ≥ 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number ≥ 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number ≥ 1, got {text!r}")
    return value


def run(args) -> int:
    """Run the subcommand for parsed ``args``; returns the exit status."""
    from ..paper import run_paper
    scenario = scenario_from_args(args)
    result = run_paper(scenario, args.out, progress=wants_progress(args), jobs=args.jobs)
    print(result.report())
    return 0
