"""``dsclab report``: the derivation as an executed notebook and a self-contained HTML page."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..report.build import FORMATS, ReportError, build_report, parse_formats
from .args import add_scenario_option, wants_progress

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    """Add the ``report`` subcommand to the subparsers ``sub`` of ``dsclab``; returns it.

    Examples
    --------
    >>> import argparse
    >>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest='command')
    >>> _ = add_parser(sub)
    >>> a = p.parse_args(['report', '--format', 'html'])
    >>> a.command, a.scenario, str(a.out), a.format, a.force
    ('report', 'paper', 'out/report', ('html',), False)
    """
    def formats(text: str) -> tuple[str, ...]:
        try:
            return parse_formats(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    formats.__name__ = "format"

    rep = sub.add_parser(
        "report", help="the derivation as an executed notebook and a self-contained HTML page",
        description="Execute the derivation notebook (the paper's equations in its order, each "
                    "derived with dsclab and checked, then Section IV's simulations, "
                    "complexity and adaptation studies) on a fresh kernel and write "
                    "DIR/derivation.ipynb and DIR/derivation.html (MathML, embedded figures, "
                    "no network needed). An existing report in DIR is not overwritten "
                    "without --force.")
    add_scenario_option(rep)
    rep.add_argument("--out", type=Path, default=Path("out/report"), metavar="DIR",
                     help="output directory")
    rep.add_argument("--force", action="store_true",
                     help="overwrite a report already in DIR")
    rep.add_argument("--format", type=formats, default=FORMATS, metavar="ipynb,html",
                     help="comma-separated output formats")
    rep.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                     help="name each cell on stderr as it runs (auto = when stderr is a "
                          "terminal)")
    return rep


def run(args) -> int:
    """Run ``dsclab report`` for parsed ``args``; returns the exit status.

    A bad scenario raises :class:`~dsclab.design.errors.ScenarioError`, an unusable
    ``--out`` (or one holding a report, without ``--force``)
    :class:`~dsclab.design.errors.OutputError` (``main`` reports either with
    status 2); a failing cell prints one line and returns 1.
    """
    progress = wants_progress(args)
    try:
        result = build_report(args.scenario, args.out, formats=args.format, progress=progress,
                              force=args.force)
    except ReportError as exc:
        print(f"dsclab report: {exc}", file=sys.stderr)
        return 1
    print(result.report())
    return 0
