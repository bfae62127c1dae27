"""``dsclab sample-rate``: the slowest controller rate within a factor of the continuous-time error."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..studies.sample_rate import sample_rate
from .args import add_scenario_option, number, scenario_from_args, wants_progress

__all__ = ["add_parser", "run", "COMMAND"]

#: The subcommand's name (this module is ``sample_rate``).
COMMAND = "sample-rate"


def add_parser(sub) -> argparse.ArgumentParser:
    """Add the ``sample-rate`` subcommand to the subparsers ``sub`` of ``dsclab``; returns it.

    Examples
    --------
    >>> import argparse
    >>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest='command')
    >>> _ = add_parser(sub)
    >>> a = p.parse_args(['sample-rate', '--factor', '2'])
    >>> a.factor, a.after, a.max_sample_time, str(a.out)
    (2.0, 20.0, 0.05, 'out/sample-rate')
    """
    positive = number(float, lambda v: math.isfinite(v) and v > 0, "a positive number",
                      name="factor")
    p = sub.add_parser(
        COMMAND, help="the slowest controller rate that keeps the tracking error near the "
                      "continuous-time controller's",
        description="Run the scenario with the continuous-time controller (the reference), then "
                    "with the sampled-data controller (the step dsclab codegen emits, at "
                    "controller.sample_time inside the RK4 plant simulation, with the scenario's "
                    "sensors and delay if any) at sample times on a geometric grid of whole "
                    "multiples of simulation.dt up to --max-sample-time, refined by bisection "
                    "to one dt step. A candidate passes when it does not diverge and its rms "
                    "position error after --after seconds is at most --factor times the "
                    "reference's. Writes DIR/sample_rate.txt, .json and .png (error ratio vs "
                    "sample time). Exit status 0 whether or not a limit is found.")
    add_scenario_option(p)
    p.add_argument("--factor", type=positive, default=1.5, metavar="F",
                   help="allowed rms position error, relative to the continuous-time "
                        "controller's")
    p.add_argument("--after", type=number(float, lambda v: math.isfinite(v) and v >= 0,
                                          "a non-negative number (seconds)", name="after"),
                   default=20.0, metavar="SECONDS",
                   help="start of the rms window (the transient before it is not counted)")
    p.add_argument("--max-sample-time", type=number(float, lambda v: math.isfinite(v) and v > 0,
                                                    "a positive number (seconds)",
                                                    name="max-sample-time"),
                   default=0.05, metavar="SECONDS",
                   help="slowest sample time tried (at least simulation.dt)")
    p.add_argument("--out", type=Path, default=Path("out/sample-rate"), metavar="DIR",
                   help="output directory")
    p.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                   help="progress bar on stderr (auto = when stderr is a terminal)")
    return p


def run(args) -> int:
    """Run ``dsclab sample-rate`` for parsed ``args``; returns the exit status (0).

    Bad input raises :class:`~dsclab.design.errors.ScenarioError` (``main``
    reports it in one line with status 2); a divergent reference run raises
    :class:`~dsclab.verify.sim.errors.DivergenceError` (status 1).
    """
    scenario = scenario_from_args(args)
    result = sample_rate(scenario, factor=args.factor, after=args.after,
                         max_sample_time=args.max_sample_time, progress=wants_progress(args),
                         out=args.out)
    print(result.report())
    return 0
