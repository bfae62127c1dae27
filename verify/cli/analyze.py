"""``dsclab analyze``: the closed loop linearized about a straight line, poles and damping.

Examples
--------
>>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest="command")
>>> a = add_parser(sub).parse_args(["--v-r", "1.0"])
>>> a.v_r, a.ahat_frozen, a.out
(1.0, None, None)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ...design.outdir import prepare_output_dir
from ...design.scenario import Scenario
from .args import add_run_options, positive_float

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    """Add this subcommand to the subparsers ``sub`` of ``dsclab``; returns its parser."""
    ana = sub.add_parser(
        "analyze", help="linearize the closed loop about a straight line: poles, damping",
        description="Linearize the DSC closed loop (error coordinates, CasADi's exact Jacobian, "
                    "compared with control.linearize) about tracking a straight line at "
                    "constant v_r, print poles, damping, natural frequencies and bandwidths, and "
                    "with --out draw the DSC filters (16), (23) against the motor pole and the "
                    "closed-loop bandwidth (filters.png).")
    add_run_options(ana)
    ana.add_argument("--v-r", type=positive_float("v_r"), default=0.5, metavar="M_PER_S",
                     help="reference speed of the straight line")
    ana.add_argument("--ahat-frozen", type=positive_float("ahat"), nargs=4, default=None,
                     metavar="A", help="freeze the four estimates at these values instead of "
                                       "keeping them as states at their equilibrium")
    ana.add_argument("--out", type=Path, default=None, metavar="DIR",
                     help="also write analysis.txt, analysis.json, filters.png")
    return ana


def run(args) -> int:
    """Run the subcommand for parsed ``args``; returns the exit status."""
    from ..studies.analyze import EquilibriumError, analyze
    scenario = Scenario.load(args.scenario)
    if args.out is not None:   # claimed before the work: a bad --out costs nothing
        prepare_output_dir(args.out)
    try:
        result = analyze(scenario, v_r=args.v_r, out=args.out,
                         ahat="states" if args.ahat_frozen is None else tuple(args.ahat_frozen))
    except EquilibriumError as exc:
        print(f"dsclab analyze: {exc}", file=sys.stderr)
        return 1
    print(result.report())
    if args.out is not None:
        print(f"wrote {args.out}/analysis.txt, analysis.json, filters.png")
    return 0
