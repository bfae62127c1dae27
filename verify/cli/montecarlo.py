"""``dsclab montecarlo``: robustness to the physical parameters, every run perturbed."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ...design.errors import ScenarioError
from ..sim.budget import check_window
from ..sim.metrics import MetricOptions
from ..studies.montecarlo import montecarlo, parse_spread
from .args import add_scenario_option, number, scenario_from_args, wants_progress

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    """Add the ``montecarlo`` subcommand to the subparsers ``sub`` of ``dsclab``; returns it.

    Examples
    --------
    >>> import argparse
    >>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest='command')
    >>> _ = add_parser(sub)
    >>> a = p.parse_args(['montecarlo', '--n', '50', '--spread', '10%'])
    >>> a.n, a.spread, a.band, a.seed, str(a.out)
    (50, 0.1, 0.1, 0, 'out/montecarlo')
    """
    def spread(text: str) -> float:
        try:
            return parse_spread(text)
        except ScenarioError as exc:
            raise argparse.ArgumentTypeError(str(exc).split(": ", 1)[1]) from None
    spread.__name__ = "spread"

    p = sub.add_parser(
        "montecarlo", help="robustness: runs with every physical parameter perturbed",
        description="Perturb every physical parameter uniformly within ±SPREAD (independently) "
                    "and draw a new disturbance seed per run; evaluate all runs with the batched "
                    "runner. Writes DIR/montecarlo.txt, .json, .png (histograms) and the worst "
                    "cases as scenario files DIR/worst-01.toml .. that reproduce them "
                    "(dsclab simulate --scenario DIR/worst-01.toml).")
    add_scenario_option(p)
    p.add_argument("--n", type=number(int, lambda v: v >= 1, "a positive integer"), default=200,
                   help="number of runs")
    p.add_argument("--spread", type=spread, default=0.2,
                   help="relative spread of every physical parameter: 0.2 or 20%%")
    p.add_argument("--seed", type=number(int, lambda v: v >= 0, "a non-negative integer"),
                   default=0, help="seed of the draws")
    p.add_argument("--band", type=number(float, lambda v: math.isfinite(v) and v > 0,
                                         "a positive number"), default=0.1, metavar="M",
                   help="tracking band on max |S11|, |S12| after 20 s (m)")
    p.add_argument("--t0", type=number(float, lambda v: math.isfinite(v) and v >= 0,
                                       "a non-negative number"), default=MetricOptions().t0,
                   metavar="SECONDS", help="start of the rms window and of the band check")
    p.add_argument("--worst", type=number(int, lambda v: v >= 0, "a non-negative integer"),
                   default=5, help="number of worst cases written as scenario files")
    p.add_argument("--workers", type=number(int, lambda v: v >= 1, "a positive integer"),
                   default=None, help="threads (default: the machine's cores)")
    p.add_argument("--out", type=Path, default=Path("out/montecarlo"), metavar="DIR",
                   help="output directory")
    p.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                   help="progress bar on stderr (auto = when stderr is a terminal)")
    return p


def run(args) -> int:
    """Run ``dsclab montecarlo`` for parsed ``args``; returns the exit status (0).

    Bad input raises :class:`~dsclab.design.errors.ScenarioError` (``main``
    reports it in one line with status 2).
    """
    scenario = scenario_from_args(args)
    progress = wants_progress(args)
    t0 = check_window(scenario.simulation.duration, getattr(args, "t0", MetricOptions().t0),
                      scenario.simulation.dt, field="--t0")
    mc = montecarlo(scenario, n=args.n, spread=args.spread, seed=args.seed, band=args.band,
                    workers=args.workers, worst=args.worst, out=args.out, progress=progress,
                    options=MetricOptions(t0=t0, max_abs=scenario.simulation.max_abs))
    print(mc.report())
    return 0
