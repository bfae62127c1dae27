"""``dsclab sensitivity``: local gradients (reverse-mode AD) or Morris / Sobol' indices of the metrics."""

from __future__ import annotations

import argparse
from pathlib import Path

from ...design.errors import ScenarioError
from ...design.outdir import prepare_output_dir
from ..sim.budget import check_window
from ..sim.metrics import MetricOptions
from ..studies.sensitivity import (
    DEFAULT_N,
    METHODS,
    Ranges,
    global_sensitivity,
    local_sensitivity,
)
from .args import (add_scenario_option, nonneg_float, nonneg_int, positive_int, scenario_from_args,
                   wants_progress)

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    """Add the ``sensitivity`` subcommand to the subparsers ``sub`` of ``dsclab``; returns it.

    Examples
    --------
    >>> import argparse
    >>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest='command')
    >>> _ = add_parser(sub)
    >>> a = p.parse_args(['sensitivity', '--method', 'sobol', '--n', '64'])
    >>> a.method, a.n, a.seed, a.ranges, str(a.out)
    ('sobol', 64, 0, 'default', 'out/sensitivity')
    """
    count = positive_int("integer")
    seed = nonneg_int("seed")
    nonneg = nonneg_float("seconds", unit="")

    p = sub.add_parser(
        "sensitivity", help="sensitivity of the metrics to the gains: local AD gradients, "
                            "Morris or Sobol' indices",
        description="--method local: exact gradients (reverse-mode AD through the whole run) of "
                    "every smooth metric w.r.t. every gain, as normalized sensitivities "
                    "d ln J / d ln p; writes DIR/sensitivity_local.txt, .json, tornado.png. "
                    "--method morris|sobol: global indices over the ranges of a TOML file "
                    "([ranges] k1 = [2.0, 4.0], gamma4 = {low = 1e-11, high = 1e-9, scale = "
                    "\"log\"}, tau2 = {factor = 2}), evaluated with the batched runner, with "
                    "bootstrap confidence intervals (SALib); writes DIR/sensitivity_METHOD.txt, "
                    ".json, .png.")
    p.add_argument("--method", choices=("local",) + METHODS, default="local",
                   help="local gradients or a global method")
    add_scenario_option(p)
    p.add_argument("--ranges", default="default", metavar="FILE.toml",
                   help="ranges of the global methods ('default': every gain within x/÷ 1.3 "
                        "of the scenario, plus a dummy)")
    p.add_argument("--n", type=count, default=None,
                   help="sample size: Morris trajectories or Sobol' base sample (power of 2) "
                        f"(default {DEFAULT_N['morris']} / {DEFAULT_N['sobol']})")
    p.add_argument("--seed", type=seed, default=0, help="seed of the sampler and the bootstrap")
    p.add_argument("--t0", type=nonneg, default=MetricOptions().t0, metavar="SECONDS",
                   help="start of the rms window (and of max |S|, the band)")
    p.add_argument("--workers", type=count, default=None,
                   help="threads (default: the machine's cores)")
    p.add_argument("--out", type=Path, default=Path("out/sensitivity"), metavar="DIR",
                   help="output directory")
    p.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                   help="progress bar on stderr (auto = when stderr is a terminal)")
    return p


def run(args) -> int:
    """Run ``dsclab sensitivity`` for parsed ``args``; returns the exit status.

    Bad input raises :class:`~dsclab.design.errors.ScenarioError` (``main``
    prints it in one line, status 2); a diverged run raises
    :class:`~dsclab.verify.sim.errors.DivergenceError` (status 1).
    """
    scenario = scenario_from_args(args)
    progress = wants_progress(args)
    t0 = check_window(scenario.simulation.duration, getattr(args, "t0", MetricOptions().t0),
                      scenario.simulation.dt, field="--t0")
    prepare_output_dir(args.out)   # claimed before the study runs
    opts = MetricOptions(t0=t0, max_abs=scenario.simulation.max_abs)
    if args.method == "local":
        if args.n is not None:
            raise ScenarioError("--n", "no sample size with --method local (it is exact)", args.n)
        if args.ranges != "default":
            raise ScenarioError("--ranges", "no ranges with --method local", args.ranges)
        result = local_sensitivity(scenario, workers=args.workers, options=opts)
    else:
        ranges = Ranges.load(args.ranges)
        try:
            result = global_sensitivity(scenario, ranges, method=args.method, n=args.n,
                                        seed=args.seed, workers=args.workers, options=opts,
                                        progress=progress)
        except ScenarioError as exc:   # name the option, as the command line spells it
            if exc.field not in ("n", "seed", "method"):
                raise
            raise ScenarioError(f"--{exc.field}", exc.expected,
                                getattr(args, exc.field)) from None
    files = result.save(args.out)
    print(result.report())
    for p in files.values():
        print(f"wrote {p}")
    return 0
