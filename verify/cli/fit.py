"""``dsclab fit``: infer the constants the paper did not print from its Fig. 2 and Fig. 3."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ...design.outdir import prepare_output_dir
from ..studies.fit import OUTPUT_FILES, fit, load_hypotheses, parse_release
from ..studies.fit.hypotheses import DEFAULT_FILE
from .args import (add_scenario_option, nonneg_int, positive_float, positive_int,
                   scenario_from_args, wants_progress)

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    """Add the ``fit`` subcommand to the subparsers ``sub`` of ``dsclab``; returns it.

    Examples
    --------
    >>> import argparse
    >>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest='command')
    >>> _ = add_parser(sub)
    >>> a = p.parse_args(['fit', '--release', 'kt1', '--release', 'gamma4=10%'])
    >>> a.release, a.starts, str(a.out)
    (['kt1', 'gamma4=10%'], 2, 'out/fit')
    """
    p = sub.add_parser(
        "fit", help="infer what the paper did not print (delta1, delta2, x2f(0), x3f(0), ...) "
                    "from its Fig. 2 and Fig. 3",
        description="Weighted least squares of the simulated curves against every digitized "
                    "panel of Fig. 2 and Fig. 3 (path included), each weighted by its reading "
                    "uncertainty, over delta1, delta2, x2f(0), x3f(0), z(0), ia(0), ahat(0) and "
                    "a time offset (and any --release'd printed constant, with a prior), by "
                    "trust-region Levenberg-Marquardt with the exact Jacobian (forward "
                    "sensitivities through the compiled rollout).  The first hypothesis of how "
                    "the paper's run was integrated and disturbed (the base) is fitted from "
                    "several starts, every other one from its optimum, and they are ranked; "
                    "one that beats the base only through the integration error of its step "
                    "(worse at half the step) is not chosen.  The stated and the fitted "
                    "scenario are then re-simulated by dsclab simulate and compared as dsclab "
                    "paper does, and the fitted one at half its step too.  Writes "
                    "DIR/paper-fitted.toml, fit.txt, fit.json, fit_fig2.png, fit_fig3.png.  "
                    "Exit 1 when the fit did not converge (the best point is still written).")
    add_scenario_option(p)
    p.add_argument("--release", action="append", default=[], metavar="NAME[=PRIOR]",
                   help="also fit this printed physical parameter or gain, with a Gaussian "
                        "prior of relative standard deviation PRIOR around the printed value "
                        "(default 20%%); repeatable")
    p.add_argument("--hypotheses", type=Path, default=None, metavar="FILE",
                   help="TOML file of [[hypothesis]] tables (integrator, dt, disturbance, hold) "
                        f"(default: the shipped {DEFAULT_FILE.name}, 9 hypotheses)")
    p.add_argument("--starts", type=positive_int("starts"), default=2, metavar="N",
                   help="starts of the base fit: the stated constants plus N - 1 seeded random "
                        "points near them")
    p.add_argument("--seed", type=nonneg_int("seed"), default=0, help="seed of the random starts")
    p.add_argument("--screen", type=positive_int("screen"), default=8, metavar="N",
                   help="residual evaluations of each hypothesis' fit from the base optimum")
    p.add_argument("--max-evaluations", type=positive_int("max-evaluations"), default=80,
                   metavar="N", help="residual evaluations per refinement start")
    p.add_argument("--until", type=positive_float("until"), default=None, metavar="SECONDS",
                   help="compare only the digitized points up to this time (default: all 60 s)")
    p.add_argument("--workers", type=positive_int("workers"), default=2, metavar="N",
                   help="worker processes")
    p.add_argument("--out", type=Path, default=Path("out/fit"), metavar="DIR",
                   help="output directory")
    p.add_argument("--force", action="store_true", help="overwrite a previous fit in DIR")
    p.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                   help="progress bar on stderr (auto = when stderr is a terminal)")
    return p


def run(args) -> int:
    """Run ``dsclab fit`` for parsed ``args``; returns the exit status.

    Bad input (an unknown ``--release`` name, a prior that is not positive, a
    hypotheses file that does not parse, a scenario that is not the paper's task)
    raises :class:`~dsclab.design.errors.ScenarioError`: one line, status 2.  A
    refinement that did not converge writes its best point and returns 1.
    """
    release = parse_release(args.release)
    hypotheses = None if args.hypotheses is None else load_hypotheses(args.hypotheses)
    scenario = scenario_from_args(args, ignores="dsclab fit")
    prepare_output_dir(args.out, force=args.force, owned=OUTPUT_FILES, what="a fit")
    result = fit(scenario, release=release, hypotheses=hypotheses, starts=args.starts,
                 seed=args.seed, screen=args.screen, max_evaluations=args.max_evaluations,
                 workers=args.workers, until=args.until, progress=wants_progress(args))
    files = result.save(args.out, force=True)
    print(result.to_text())
    for p in files.values():
        print(f"wrote {p}")
    if not result.converged:
        print(f"dsclab fit: {result.summary_line()}", file=sys.stderr)
        return 1
    return 0
