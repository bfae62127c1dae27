"""``dsclab guarantee``: Theorem 1 in numbers for a scenario, and the bound against its run.

Exit status 0 when the question was answered, whatever the answer: "not covered" is a
finding, carried by the table's verdict and the JSON's ``covered``.  Bad input (--mu not a
finite number ≥ :data:`MU_MIN`, --starts < 1, a bad scenario) gets one line and status 2.

Examples
--------
>>> import argparse
>>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest="command")
>>> a = add_parser(sub).parse_args(["--mu", "0.5", "--starts", "2", "--format", "json"])
>>> a.mu, a.starts, a.seed, a.format, a.out
(0.5, 2, 0, 'json', None)
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from ...design.outdir import prepare_output_dir
from .args import (add_scenario_option, nonneg_int, number, positive_int, scenario_from_args,
                   wants_progress)

__all__ = ["add_parser", "run", "MU_MIN"]

#: The smallest level --mu accepts: A1, A2 are scaled by √(2μ), and the maximization of
#: ‖Ξ‖ over a set of radius below ~1e-150 loses every digit in floating point.
MU_MIN = 1e-300


def add_parser(sub) -> argparse.ArgumentParser:
    """Add this subcommand to the subparsers ``sub`` of ``dsclab``; returns its parser."""
    p = sub.add_parser(
        "guarantee", help="Theorem 1 in numbers: zeta, epsilon, V(0), p1, p2, the ultimate "
                          "bound, and the bound against the run",
        description="Evaluate what Theorem 1 guarantees for the scenario's gains: the entries "
                    "of zeta's min in (39), epsilon, M_m, L_a,M, the sign conditions, "
                    "p1 = sup|Xi1| on A1 and p2 = sup|Xi2| on A2 at a level mu (multi-start "
                    "IPOPT: numeric lower bounds), V(0), whether a level mu meets every "
                    "condition, the ultimate bound and the time to reach it; then V(t) and "
                    "dV/dt along the simulated run against -2 zeta (V - V_p) + epsilon. "
                    "Exit 0 when it ran (covered or not: see the verdict / JSON 'covered').")
    add_scenario_option(p)
    p.add_argument("--mu", type=number(float, lambda v: math.isfinite(v) and v >= MU_MIN,
                                       f"a positive number of at least {MU_MIN:g}", name="mu"),
                   default=None, metavar="MU",
                   help="the level mu to evaluate (default: the smallest level covering V(0) "
                        "where the conditions can hold at p -> 0, else V(0) if V(0) < mu*, else "
                        "0.9 mu*; and a search across the admissible range)")
    p.add_argument("--starts", type=positive_int("starts"), default=8, metavar="N",
                   help="IPOPT starts per p-maximization")
    p.add_argument("--seed", type=nonneg_int("seed"), default=0,
                   help="seed of the IPOPT start points")
    p.add_argument("--format", choices=("table", "json"), default="table", help="output format")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="also write guarantee.txt, guarantee.json, guarantee.png to DIR")
    p.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                   help="progress bar on stderr (auto = when stderr is a terminal)")
    return p


def run(args) -> int:
    """Run ``dsclab guarantee`` for parsed ``args``; returns the exit status (0: it ran)."""
    from ..studies.guarantee import guarantee
    scenario = scenario_from_args(args, ignores="dsclab guarantee")
    if args.out is not None:   # claimed before the work: a bad --out costs nothing
        prepare_output_dir(args.out)
    g = guarantee(scenario, mu=args.mu, starts=args.starts, seed=args.seed,
                  progress=wants_progress(args))
    print(g.to_table() if args.format == "table" else json.dumps(g.to_dict(), indent=2, allow_nan=False))
    if args.out is not None:
        for p in g.save(args.out).values():
            print(f"wrote {p}")
    return 0
