"""``dsclab analyze``: the closed loop linearized at the point the run reaches, poles and damping.

Examples
--------
>>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest="command")
>>> a = add_parser(sub).parse_args(["--at", "55"])
>>> a.point, a.at, a.v_r, a.ahat_frozen, a.out
(None, 55.0, None, None, None)
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ...design.outdir import prepare_output_dir
from .args import (HelpFormatter, add_run_options, number, positive_float,
                   scenario_from_args)

__all__ = ["add_parser", "run"]

_EXAMPLES = """\
examples:
  dsclab analyze                          at the point the paper run reaches at t = 60 s
  dsclab analyze --at 9.5                 ... at t = 9.5 s (the straight line of 5-10 s)
  dsclab analyze --point sigma-equilibrium --v-r 0.5
                                          at the σ-modification equilibrium of the estimates
  dsclab analyze --ahat-frozen 10 3.6 0.033 3.5e-6 --out out/analysis
"""


class _Formatter(HelpFormatter):
    """:class:`~.args.HelpFormatter`, keeping the line breaks of the examples (the epilog)."""

    def _fill_text(self, text, width, indent):
        if "\n" in text:
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


def add_parser(sub) -> argparse.ArgumentParser:
    """Add this subcommand to the subparsers ``sub`` of ``dsclab``; returns its parser."""
    ana = sub.add_parser(
        "analyze", help="linearize the closed loop where the run gets to: poles, damping",
        description="Linearize the DSC closed loop (error coordinates, CasADi's exact Jacobian, "
                    "compared with control.linearize) and print poles, damping, natural "
                    "frequencies and bandwidths; with --out also draw the DSC filters (16), (23) "
                    "against the motor pole and the closed-loop bandwidth (filters.png). By "
                    "default the operating point is the one the scenario's run reaches: the "
                    "scenario is run (with its disturbance, if it has one) and the estimates "
                    "and the straight-line reference are read at the end of the run (or --at), "
                    "the estimates frozen there; the first line of the output names the point. "
                    "--point sigma-equilibrium linearizes instead at the σ-modification "
                    "equilibrium of all states, estimates included, which a run of the paper's "
                    "length does not approach.",
        epilog=_EXAMPLES, formatter_class=_Formatter)
    add_run_options(ana)
    ana.add_argument("--point", choices=("reached", "sigma-equilibrium"), default=None,
                     help="operating point: where the run gets to (estimates and reference "
                          "read from it), or the σ-modification equilibrium (default: reached; "
                          "with --ahat-frozen, the given estimates)")
    ana.add_argument("--at", type=number(float, math.isfinite, "a finite number (seconds)",
                                         name="at"),
                     default=None, metavar="T",
                     help="time of the run (s, within [0, duration]) to read the point at; if "
                          "the reference is not a straight line there, the last time before "
                          "where it is (said so) (default: the end of the run)")
    ana.add_argument("--v-r", type=positive_float("v_r", unit=" (m/s)"), default=None,
                     metavar="M_PER_S",
                     help="reference speed of the straight line, for --point sigma-equilibrium "
                          "and --ahat-frozen (default: 0.5)")
    ana.add_argument("--ahat-frozen", type=number(float, math.isfinite, "a finite number",
                                                  name="ahat"), nargs=4, default=None,
                     metavar="A", help="freeze the four estimates at these values (a given "
                                       "point, not read from a run)")
    ana.add_argument("--out", type=Path, default=None, metavar="DIR",
                     help="also write analysis.txt, analysis.json, filters.png")
    return ana


def _error(message: str) -> int:
    print(f"dsclab analyze: error: {message}", file=sys.stderr)
    return 2


def run(args) -> int:
    """Run the subcommand for parsed ``args``; returns the exit status."""
    from ..studies.analyze import EquilibriumError, OperatingPointError, analyze
    point = args.point
    if args.ahat_frozen is not None:
        if point is not None:
            return _error(f"--ahat-frozen: cannot be combined with --point {point} (the "
                          "given estimates are the point)")
        point = "given"
    point = point or "reached"
    if point == "reached" and args.v_r is not None:
        return _error("--v-r: the reached point takes v_r from the run; use it with "
                      "--point sigma-equilibrium or --ahat-frozen")
    if point != "reached" and args.at is not None:
        return _error(f"--at: applies to --point reached, not to "
                      f"{'--ahat-frozen' if point == 'given' else '--point ' + point}")
    scenario = scenario_from_args(args, ignores="dsclab analyze")
    if scenario.controller.kind != "dsc":
        return _error(f"--scenario: analyze linearizes the DSC closed loop; the scenario's "
                      f"controller.kind is {scenario.controller.kind!r}")
    duration = scenario.simulation.duration
    if args.at is not None and not 0.0 <= args.at <= duration:
        return _error(f"argument --at: expected a time in [0, {duration:g}] s (the "
                      f"scenario's run), got {args.at:g}")
    if args.out is not None:   # claimed before the work: a bad --out costs nothing
        prepare_output_dir(args.out)
    options = ({"point": "reached", "at": args.at} if point == "reached" else
               {"point": point, "v_r": args.v_r,
                "ahat": "states" if point == "sigma-equilibrium" else tuple(args.ahat_frozen)})
    try:
        result = analyze(scenario, out=args.out, **options)
    except OperatingPointError as exc:
        return _error(str(exc))
    except EquilibriumError as exc:
        print(f"dsclab analyze: {exc}", file=sys.stderr)
        return 1
    print(result.report())
    if args.out is not None:
        print(f"wrote {args.out}/analysis.txt, analysis.json, filters.png")
    return 0
