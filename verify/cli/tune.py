"""``dsclab tune``: gains designed with exact gradients (or for Theorem 1's guarantee, ``--certified``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ...design.errors import ScenarioError
from ...design.outdir import prepare_output_dir
from ...design.params import Gains
from ..sim.budget import check_window
from ..studies.tune import DEFAULT_VARY, OBJECTIVES, TuneInfeasibleError, tune
from .args import (add_scenario_option, nonneg_float, nonneg_int, positive_float, positive_int,
                   scenario_from_args, wants_progress)

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    """Add the ``tune`` subcommand to the subparsers ``sub`` of ``dsclab``; returns it.

    Examples
    --------
    >>> import argparse
    >>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest='command')
    >>> _ = add_parser(sub)
    >>> a = p.parse_args(['tune', '--vary', 'k1,k2', '--seeds', '1'])
    >>> a.vary, a.seeds, a.objective, a.u_max, str(a.out)
    ('k1,k2', 1, 'rms_pos', None, 'out/tune')
    """
    p = sub.add_parser(
        "tune", help="gains designed with exact gradients (projected BFGS, multi-start)",
        description="Minimize a run metric after T0 (default: the rms position error, averaged "
                    "over --seeds disturbance seeds other than the scenario's own) over the "
                    "chosen gains in log space, with exact reverse-mode gradients through the "
                    "compiled rollout, subject to a box (x/÷ 5 of the scenario's values), tau2, "
                    "tau3 above RK4's stability limit with a factor 2 of margin, the whole-run "
                    "max |u| <= --u-max and no divergence.  The tuned gains are re-simulated with "
                    "the scenario's own seed and with fresh seeds.  Writes DIR/tuned.toml, "
                    "tune.txt, tune.json, convergence.png, before_after.png.  --certified: gains "
                    "for which Theorem 1's guarantee is non-vacuous (or why none exist).")
    add_scenario_option(p)
    group = p.add_mutually_exclusive_group()
    group.add_argument("--vary", default=None, metavar="k1,k2,...",
                       help=f"gains to tune (default: {','.join(DEFAULT_VARY)})")
    group.add_argument("--all", action="store_true", help="tune all 17 gains")
    p.add_argument("--objective", default="rms_pos", metavar="NAME",
                   help=f"metric to minimize: {', '.join(OBJECTIVES)}")
    p.add_argument("--energy-weight", type=nonneg_float("energy-weight", unit=""), default=0.0,
                   metavar="W", help="add W * energy to the objective")
    p.add_argument("--seeds", type=positive_int("seeds"), default=2, metavar="N",
                   help="training disturbance seeds (the scenario's seed + 1 ... + N)")
    p.add_argument("--u-max", type=positive_float("u-max", unit=" (volts)"), default=None,
                   metavar="V", help="bound on the whole-run max |u| (default: the scenario's "
                                     "own peak at its stated gains)")
    p.add_argument("--starts", type=positive_int("starts"), default=3, metavar="N",
                   help="starts: the scenario's gains plus N - 1 seeded random feasible points")
    p.add_argument("--max-iter", type=positive_int("max-iter"), default=25, metavar="N",
                   help="iterations per start")
    p.add_argument("--validation-seeds", type=nonneg_int("validation-seeds"), default=5,
                   metavar="N", help="fresh seeds of the validation re-simulation")
    p.add_argument("--t0", type=nonneg_float("t0"), default=None, metavar="SECONDS",
                   help="start of the rms window (default: 20 s)")
    p.add_argument("--certified", action="store_true",
                   help="optimize Theorem 1's guarantee instead (see dsclab guarantee)")
    p.add_argument("--seed", type=nonneg_int("seed"), default=0, help="seed of the random starts")
    p.add_argument("--workers", type=positive_int("workers"), default=None,
                   help="threads (default: the machine's cores)")
    p.add_argument("--out", type=Path, default=Path("out/tune"), metavar="DIR",
                   help="output directory")
    p.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                   help="progress bar on stderr (auto = when stderr is a terminal)")
    return p


def _vary(args) -> tuple[str, ...] | None:
    if args.all:
        return Gains.names()
    if args.vary is None:
        return None
    names = tuple(v.strip() for v in args.vary.split(","))
    for v in names:
        if v not in Gains.names():
            raise ScenarioError("--vary", "gain names separated by commas ("
                                + ", ".join(Gains.names()) + ")", v)
    if len(set(names)) != len(names):
        raise ScenarioError("--vary", "each gain once", args.vary)
    return names


def run(args) -> int:
    """Run ``dsclab tune`` for parsed ``args``; returns the exit status.

    Bad input raises :class:`~dsclab.design.errors.ScenarioError` (one line, status 2);
    no feasible point prints the best infeasible point and the binding constraint
    (one line, status 1).
    """
    if args.objective not in OBJECTIVES:
        raise ScenarioError("--objective", "a metric of " + ", ".join(OBJECTIVES), args.objective)
    vary = _vary(args)
    scenario = scenario_from_args(args, ignores="dsclab tune")
    if args.t0 is not None:
        check_window(scenario.simulation.duration, args.t0, scenario.simulation.dt, field="--t0")
    prepare_output_dir(args.out)   # claimed before the work
    if args.certified:
        from ..studies.tune_certified import tune_certified
        result = tune_certified(scenario, starts=args.starts, seed=args.seed,
                                progress=wants_progress(args))
        files = result.save(args.out)
        print(result.report())
        for p in files.values():
            print(f"wrote {p}")
        return 0
    try:
        result = tune(scenario, vary=vary, objective=args.objective,
                      energy_weight=args.energy_weight, seeds=args.seeds, u_max=args.u_max,
                      starts=args.starts, max_iter=args.max_iter,
                      validation_seeds=args.validation_seeds, seed=args.seed, t0=args.t0,
                      progress=wants_progress(args), workers=args.workers)
    except TuneInfeasibleError as exc:
        print(f"dsclab tune: {exc}", file=sys.stderr)
        return 1
    files = result.save(args.out)
    print(result.report())
    for p in files.values():
        print(f"wrote {p}")
    return 0
