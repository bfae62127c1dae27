"""The ``dsclab`` command line.

Every bad input (unknown option, malformed value, invalid scenario file) is
reported in one line naming the option or field, with exit status 2 and no
traceback.  A run that diverges exits with status 1 and says when, which
signal and what to try.

Examples
--------
>>> main(["--version"])  # doctest: +ELLIPSIS
dsclab ...
0
"""

from __future__ import annotations

import argparse
import math
import sys
from importlib import metadata
from pathlib import Path
from typing import Sequence

from ..design.errors import ScenarioError
from ..design.scenario import BUILTIN_SCENARIOS, Scenario
from .errors import DivergenceError

__all__ = ["main", "build_parser"]

_EPILOG = """\
examples:
  dsclab paper --out out/paper            reproduce Section IV (Fig. 2, Fig. 3) of the paper
  dsclab simulate --noise off --out out/run
  dsclab simulate --scenario my_robot.toml --integrator cvodes --out out/mine
  dsclab check                            machine-check every step of the derivation
  dsclab check --only eq36 remark4 --format json
  dsclab simulate --help                  options of one command
"""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2) instead of usage dumps."""

    def error(self, message: str):  # noqa: D401 (argparse API)
        self.exit(2, f"{self.prog}: error: {message}\n")


def _positive(name: str):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a positive number (seconds), got {text!r}")
        if not math.isfinite(value) or value <= 0:
            raise argparse.ArgumentTypeError(f"expected a positive number (seconds), got {text!r}")
        return value
    parse.__name__ = name
    return parse


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}")
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}")
    return value


def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="paper", metavar="paper|FILE.toml",
                   help="built-in scenario (%s) or a scenario TOML file (default: paper)"
                        % ", ".join(BUILTIN_SCENARIOS))
    p.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                   help="progress bar on stderr (default: auto = when stderr is a terminal)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``dsclab`` (subcommands ``simulate``, ``paper``, ``check``)."""
    parser = _Parser(
        prog="dsclab",
        description="dsclab: design, check, simulate and generate code for the adaptive "
                    "dynamic-surface controller of Park, Yoo, Park & Choi (2010) for "
                    "electrically driven nonholonomic mobile robots.",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    sim = sub.add_parser(
        "simulate", help="run one closed-loop simulation and draw Fig. 2 / Fig. 3",
        description="Simulate the closed loop (robot kinematics, dynamics, DC motors, DSC "
                    "controller, reference robot) of a scenario. Writes DIR/trace.npz, "
                    "DIR/summary.json, DIR/fig2.png and DIR/fig3.png (with the paper's "
                    "digitized curves overlaid).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    _add_run_options(sim)
    sim.add_argument("--noise", choices=("on", "off"), default=None,
                     help="disturbance torque on or off (default: as in the scenario)")
    sim.add_argument("--seed", type=_seed, default=None,
                     help="disturbance seed (default: as in the scenario)")
    sim.add_argument("--dt", type=_positive("dt"), default=None,
                     help="integration step in s (default: scenario, 0.001 for the paper)")
    sim.add_argument("--duration", type=_positive("duration"), default=None,
                     help="simulated time in s (default: scenario, 60 for the paper)")
    sim.add_argument("--integrator", choices=("rk4", "cvodes"), default=None,
                     help="fixed-step compiled RK4, or CasADi's adaptive cvodes for stiff gain "
                          "sets (default: scenario)")
    sim.add_argument("--out", type=Path, default=Path("out/simulate"), metavar="DIR",
                     help="output directory")

    pap = sub.add_parser(
        "paper", help="reproduce the paper's Section IV (the main job)",
        description="Run the paper's scenario with and without disturbance, draw Fig. 2 and "
                    "Fig. 3 next to the digitized paper curves and write a comparison "
                    "(rms difference per panel).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    _add_run_options(pap)
    pap.add_argument("--out", type=Path, default=Path("out/paper"), metavar="DIR",
                     help="output directory")

    chk = sub.add_parser(
        "check", help="machine-check every step of the paper's derivation",
        description="Run the registry of checks, one per claim of the paper (equations, "
                    "remarks, assumptions, the Property, Section IV's units), and print "
                    "id, verdict (holds / holds if / refuted / numeric only / misprint), "
                    "time, claim, method and evidence. Exit status 0 when every verdict "
                    "is the one recorded in the registry, 1 when any differs.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    chk.add_argument("--only", nargs="+", metavar="ID", default=None,
                     help="run only these check ids (e.g. eq36 remark4)")
    chk.add_argument("--format", choices=("table", "json"), default="table",
                     help="output format")
    chk.add_argument("--out", type=Path, default=None, metavar="FILE",
                     help="also write the output to FILE")
    chk.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                     help="name each check on stderr as it starts (auto = when stderr is a "
                          "terminal)")
    return parser


def _load_scenario(args) -> Scenario:
    scenario = Scenario.load(args.scenario)
    if getattr(args, "noise", None) is not None:
        scenario = scenario.with_noise(args.noise == "on")
    if getattr(args, "seed", None) is not None:
        scenario = scenario.with_noise(scenario.disturbance.kind != "none", seed=args.seed)
    changes = {k: getattr(args, k) for k in ("dt", "duration", "integrator")
               if getattr(args, k, None) is not None}
    if changes:
        try:
            scenario = scenario.with_simulation(**changes)
        except ScenarioError as exc:  # e.g. --dt larger than --duration
            raise ScenarioError(f"--{exc.field.split('.')[-1]}", exc.expected,
                                changes.get(exc.field.split(".")[-1])) from None
    return scenario


def _progress(args) -> bool:
    return args.progress == "on" or (args.progress == "auto" and sys.stderr.isatty())


def _cmd_simulate(args) -> int:
    from .run import run_simulation
    scenario = _load_scenario(args)
    result = run_simulation(scenario, args.out, progress=_progress(args))
    print(result.report())
    return 0


def _cmd_paper(args) -> int:
    from .paper import run_paper
    scenario = Scenario.load(args.scenario)
    result = run_paper(scenario, args.out, progress=_progress(args))
    print(result.report())
    return 0


def _cmd_check(args) -> int:
    from .checks import UnknownCheckError, _stderr_progress, run_checks
    try:
        report = run_checks(only=args.only,
                            progress=_stderr_progress if _progress(args) else None)
    except UnknownCheckError as exc:
        print(f"dsclab check: error: --only: {exc}", file=sys.stderr)
        return 2
    text = report.to_json() if args.format == "json" else report.to_table()
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n", encoding="utf-8")
    return 0 if report.ok else 1


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``dsclab`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        print(f"dsclab {metadata.version('dsclab')}")
        return 0
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return {"simulate": _cmd_simulate, "paper": _cmd_paper,
                "check": _cmd_check}[args.command](args)
    except ScenarioError as exc:
        print(f"dsclab {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except DivergenceError as exc:
        print(f"dsclab {args.command}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"dsclab {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
