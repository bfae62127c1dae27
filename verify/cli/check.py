"""``dsclab check``: the registry of derivation checks, with the recorded verdicts as exit status.

Examples
--------
>>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest="command")
>>> add_parser(sub).parse_args(["--only", "eq36", "remark4"]).only
['eq36', 'remark4']
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ...design.outdir import prepare_output_file
from .args import wants_progress

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    """Add this subcommand to the subparsers ``sub`` of ``dsclab``; returns its parser."""
    chk = sub.add_parser(
        "check", help="machine-check every step of the paper's derivation",
        description="Run the registry of checks, one per claim of the paper (equations, "
                    "remarks, assumptions, the Property, Section IV's units), and print "
                    "id, verdict (holds / holds if / refuted / numeric only / misprint), "
                    "time, claim, method and evidence. Exit status 0 when every verdict "
                    "is the one recorded in the registry, 1 when any differs.")
    chk.add_argument("--only", nargs="+", metavar="ID", default=None,
                     help="run only these check ids (e.g. eq36 remark4)")
    chk.add_argument("--format", choices=("table", "json"), default="table",
                     help="output format")
    chk.add_argument("--out", type=Path, default=None, metavar="FILE",
                     help="also write the output to FILE")
    chk.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                     help="name each check on stderr as it starts (auto = when stderr is a "
                          "terminal)")
    return chk


def _stderr_progress(spec) -> None:  # pragma: no cover - interactive only
    print(f"  checking {spec.id} ...", file=sys.stderr, flush=True)


def run(args) -> int:
    """Run the subcommand for parsed ``args``; returns the exit status."""
    from ..studies.checks import UnknownCheckError, run_checks
    if args.out is not None:   # claimed before the checks run: a bad --out costs nothing
        prepare_output_file(args.out)
    try:
        report = run_checks(only=args.only,
                            progress=_stderr_progress if wants_progress(args) else None)
    except UnknownCheckError as exc:
        print(f"dsclab check: error: --only: {exc}", file=sys.stderr)
        return 2
    text = report.to_json() if args.format == "json" else report.to_table()
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n", encoding="utf-8")
    return 0 if report.ok else 1
