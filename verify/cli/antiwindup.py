"""``dsclab antiwindup``: voltage limits with and without frozen adaptation, against no limit.

Examples
--------
>>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest="command")
>>> a = add_parser(sub).parse_args(["--u-max", "12", "18"])
>>> a.u_max, a.after, str(a.out), a.scenario
([12.0, 18.0], 20.0, 'out/antiwindup', 'paper')
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .args import add_run_options, nonneg_float, positive_float, scenario_from_args, wants_progress

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    """Add the ``antiwindup`` subcommand to the subparsers ``sub`` of ``dsclab``; returns it."""
    from ..studies.antiwindup import DEFAULT_U_MAX
    p = sub.add_parser(
        "antiwindup", help="actuator voltage limits: tracking with and without anti-windup",
        description="Run the scenario without actuator limits and, for each voltage limit V, "
                    "with [actuator] u_max = [V, V]: once with the adaptation laws (15), (22), "
                    "(27) integrating while the voltage is clamped, once with "
                    "freeze_adaptation (dahat/dt = 0 while clamped). Reports per run the rms "
                    "position error and rms S11, S12, Sbar13 after the transient (t >= --after), "
                    "the saturated fraction and time at the limit, the peak |ahat_i| and the "
                    "divergence if any. Theorem 1 assumes no limits: the limited runs are "
                    "numeric evidence only. Writes DIR/antiwindup.txt, .json and .png "
                    "(position error, u with the limits dashed, an estimate).")
    add_run_options(p)
    p.add_argument("--u-max", type=positive_float("u-max", unit=" (volts)"), nargs="+",
                   default=list(DEFAULT_U_MAX), metavar="V",
                   help="voltage limits, each applied to both wheels (V) (default: "
                        + " ".join(f"{v:g}" for v in DEFAULT_U_MAX) + ")")
    p.add_argument("--after", type=nonneg_float("after"), default=20.0, metavar="SECONDS",
                   help="start of the rms window: after the transient (s)")
    p.add_argument("--out", type=Path, default=Path("out/antiwindup"), metavar="DIR",
                   help="output directory")
    return p


def run(args) -> int:
    """Run ``dsclab antiwindup`` for parsed ``args``; returns the exit status (0).

    Bad input raises :class:`~dsclab.design.errors.ScenarioError` (exit 2 with its
    one line); a run that diverges is reported in the table, not as an error.
    """
    from ..studies.antiwindup import antiwindup
    scenario = scenario_from_args(args)
    result = antiwindup(scenario, u_max=args.u_max, after=args.after,
                        progress=wants_progress(args), out=args.out)
    print(result.report())
    return 0
