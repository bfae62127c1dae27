"""``dsclab sweep``: many runs over gains or physical parameters, resumable, with plots.

``python -m dsclab.verify.cli.sweep ARGS`` runs the subcommand on its own.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from ...design.errors import ScenarioError
from ...design.params import PhysicalParams
from ..studies.sweep import (
    Axis,
    DaskMissingError,
    SchedulerError,
    SweepError,
    SweepSpec,
    default_metric_options,
    parse_axis,
    run_sweep,
)
from .args import (Parser, add_scenario_option, nonneg_float, positive_float, positive_int,
                   scenario_from_args, wants_progress)

__all__ = ["add_parser", "run", "command_line", "main"]


def _axis_arg(text: str) -> Axis:
    try:
        return parse_axis(text)
    except SweepError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--vary: ")
                                         .removeprefix("--vary ")) from None


_axis_arg.__name__ = "NAME=SPEC"


def add_parser(sub) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to the subparsers ``sub`` of ``dsclab``; returns it.

    Examples
    --------
    >>> import argparse
    >>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest='command')
    >>> _ = add_parser(sub)
    >>> a = p.parse_args(['sweep', '--vary', 'k1=1:5:5', '--vary', 'k2=1,2', '--grid'])
    >>> a.command, [x.name for x in a.vary], a.mode, a.seeds, str(a.out)
    ('sweep', ['k1', 'k2'], 'grid', 1, 'out/sweep')
    """
    sw = sub.add_parser(
        "sweep", help="many runs over gains / physical parameters, resumable, plots",
        description="Run the scenario over a set of gains or physical parameters, each "
                    "NAME=SPEC varied one at a time (--oat, the default) or on the Cartesian "
                    "product (--grid); SPEC is lo:hi:n, log:lo:hi:n or a list v1,v2,... "
                    "Every block of runs is one call of the compiled batch runner (no "
                    "recompilation per point), in parallel local processes or on a Dask "
                    "cluster (--scheduler). Writes DIR/results.csv (one row per run, "
                    "appended as blocks finish), DIR/meta.json and DIR/plots/*.png; a killed "
                    "sweep is finished with --resume.",
        epilog="names: k1..k5, gamma1..gamma4, sigma (sigma1..sigma4 together), sigma1..sigma4, "
               "tau2, tau3, delta1, delta2, and the physical parameters "
               + ", ".join(PhysicalParams.names()))
    add_scenario_option(sw)
    sw.add_argument("--vary", type=_axis_arg, action="append", required=True,
                    metavar="NAME=SPEC", help="a parameter and its values (repeatable)")
    mode = sw.add_mutually_exclusive_group()
    mode.add_argument("--oat", dest="mode", action="store_const", const="oat",
                      help="vary each parameter alone, the others at the scenario values "
                           "(default)")
    mode.add_argument("--grid", dest="mode", action="store_const", const="grid",
                      help="the Cartesian product of all values")
    sw.set_defaults(mode="oat")
    sw.add_argument("--seeds", type=positive_int("seeds"), default=1, metavar="N",
                    help="disturbance seeds per point: the scenario's seed and the N-1 after "
                         "it (default: 1; ignored without disturbance)")
    sw.add_argument("--workers", type=positive_int("workers"), default=None, metavar="N",
                    help="local worker processes (default: the machine's cores)")
    sw.add_argument("--block", type=positive_int("block"), default=None, metavar="RUNS",
                    help="runs per compiled call (default: about 0.5 s of work, at most 64)")
    sw.add_argument("--out", type=Path, default=Path("out/sweep"), metavar="DIR",
                    help="output directory (default: out/sweep)")
    again = sw.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true",
                       help="finish the sweep in DIR: keep its complete rows, run the rest")
    again.add_argument("--force", action="store_true",
                       help="start over even if DIR/results.csv has rows")
    sw.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="run the blocks on this Dask distributed scheduler "
                         "(e.g. tcp://10.0.0.5:8786; needs dask[distributed])")
    sw.add_argument("--noise", choices=("on", "off"), default=None,
                    help="disturbance on or off (default: as in the scenario)")
    sw.add_argument("--duration", type=positive_float("duration"), default=None,
                    help="simulated time in s (default: the scenario's)")
    sw.add_argument("--t0", type=nonneg_float("t0"), default=None,
                    help="start of the rms/max window of the metrics in s (default: 20, or "
                         "half the duration when shorter)")
    sw.add_argument("--no-plots", action="store_true", help="do not draw DIR/plots/*.png")
    sw.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                    help="progress bar with ETA on stderr (default: auto = when stderr is a "
                         "terminal)")
    return sw


def command_line(args) -> list[str]:
    """The ``dsclab sweep`` command equivalent to parsed ``args`` (recorded in meta.json).

    Examples
    --------
    >>> import argparse
    >>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest='command')
    >>> _ = add_parser(sub)
    >>> ' '.join(command_line(p.parse_args(['sweep', '--vary', 'k1=1:5:5', '--seeds', '2'])))
    'dsclab sweep --scenario paper --vary k1=1:5:5 --oat --seeds 2 --out out/sweep'
    """
    cmd = ["dsclab", "sweep", "--scenario", str(args.scenario)]
    for a in args.vary:
        cmd += ["--vary", f"{a.name}={a.spec}"]
    cmd += [f"--{args.mode}", "--seeds", str(args.seeds), "--out", str(args.out)]
    for name in ("workers", "block", "scheduler", "noise", "duration", "t0"):
        v = getattr(args, name, None)
        if v is not None:
            cmd += [f"--{name}", str(v)]
    for name in ("resume", "force", "no_plots"):
        if getattr(args, name, False):
            cmd.append("--" + name.replace("_", "-"))
    return cmd


def run(args) -> int:
    """Run ``dsclab sweep`` for parsed ``args``; returns the exit status.

    Invalid options, scenarios and output directories print one line and return 2
    (:class:`SweepError` and :class:`~dsclab.design.errors.ScenarioError`, and a
    missing dask); an unreachable scheduler returns 1; an interrupt 130 (the
    rows written so far are kept: finish with ``--resume``).
    """
    progress = wants_progress(args)
    try:
        scenario = scenario_from_args(args)
        if getattr(args, "noise", None) is not None:
            scenario = scenario.with_noise(args.noise == "on")
        if getattr(args, "duration", None) is not None:
            try:
                scenario = scenario.with_simulation(duration=args.duration)
            except ScenarioError as exc:
                raise SweepError("--duration", exc.expected, args.duration) from None
        spec = SweepSpec(tuple(args.vary), args.mode)
        options = (default_metric_options(scenario, t0=args.t0)
                   if getattr(args, "t0", None) is not None else None)
        result = run_sweep(scenario, spec, out=args.out, workers=args.workers,
                           resume=args.resume, force=args.force, seeds=args.seeds,
                           scheduler=args.scheduler, progress=progress, block=args.block,
                           metric_options=options, plots=not args.no_plots,
                           command=command_line(args))
    except (ScenarioError, DaskMissingError) as exc:
        print(f"dsclab sweep: error: {exc}", file=sys.stderr)
        return 2
    except SchedulerError as exc:
        print(f"dsclab sweep: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"dsclab sweep: interrupted; the finished runs are in {args.out}/results.csv "
              "(finish with --resume)", file=sys.stderr)
        return 130
    print(result.report())
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m dsclab.verify.cli.sweep ARGS``: the ``dsclab sweep`` command on its own.

    Examples
    --------
    >>> main(['--vary', 'k9=1:2:2'])
    Traceback (most recent call last):
    ...
    SystemExit: 2
    """
    parser = Parser(prog="dsclab")
    sub = parser.add_subparsers(dest="command", parser_class=Parser)
    add_parser(sub)
    args = parser.parse_args(["sweep", *(sys.argv[1:] if argv is None else argv)])
    return run(args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
