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
import sys
from importlib import metadata
from pathlib import Path
from typing import Sequence

from ..design.errors import ScenarioError
from ..design.scenario import BUILTIN_SCENARIOS, Scenario
from .cliargs import nonneg_int, positive_float, wants_progress
from .errors import DivergenceError

__all__ = ["main", "build_parser"]

_EPILOG = """\
examples:
  dsclab paper --out out/paper            reproduce Section IV (Fig. 2, Fig. 3) of the paper
  dsclab simulate --noise off --out out/run
  dsclab simulate --scenario my_robot.toml --integrator cvodes --out out/mine
  dsclab simulate --controller backstepping --out out/bs
  dsclab check                            machine-check every step of the derivation
  dsclab check --only eq36 remark4 --format json
  dsclab codegen --out out/c --harness --with-plant && make -C out/c
  dsclab simulate --noise off --controller-lib out/c/libdsc.so --out out/c-run
  dsclab complexity --out out/complexity  Remark 3: DSC vs backstepping, measured
  dsclab analyze --out out/analysis       poles and damping about a straight line
  dsclab report --out out/report          the derivation as a notebook and an HTML page
  dsclab sweep --vary k1=1:5:9 --vary tau2=log:0.002:0.05:7 --out out/sweep
  dsclab sweep --vary k1=log:1.5:6:10 --vary k2=log:1.5:6:10 --grid --seeds 3
  dsclab sweep ... --resume               finish a killed sweep (same options)
  dsclab sensitivity --method local       d ln J / d ln p for every gain (reverse-mode AD)
  dsclab sensitivity --method sobol --n 64
  dsclab montecarlo --n 200 --spread 20%  robustness to the physical parameters
  dsclab simulate --help                  options of one command
"""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2) instead of usage dumps."""

    def error(self, message: str):  # noqa: D401 (argparse API)
        self.exit(2, f"{self.prog}: error: {message}\n")


_positive = positive_float
_seed = nonneg_int("seed")


def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="paper", metavar="paper|FILE.toml",
                   help="built-in scenario (%s) or a scenario TOML file (default: paper)"
                        % ", ".join(BUILTIN_SCENARIOS))
    p.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                   help="progress bar on stderr (default: auto = when stderr is a terminal)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``dsclab`` (see the epilog for the subcommands)."""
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
    sim.add_argument("--controller", choices=("dsc", "backstepping"), default=None,
                     help="the paper's DSC controller, or the backstepping baseline (filters "
                          "replaced by exact derivatives along the nominal model) "
                          "(default: scenario, dsc)")
    sim.add_argument("--adaptation", choices=("sigma", "e-mod", "projection"), default=None,
                     help="robustifying term of the adaptation laws (Remark 6): the paper's "
                          "sigma-modification, e-modification or projection; constants from the "
                          "scenario's [controller] table (default: scenario, sigma)")
    sim.add_argument("--discretization", choices=("continuous", "euler", "rk4"), default=None,
                     help="controller in continuous time (integrated with the plant) or as the "
                          "sampled-data step of generated C code, once per --dt "
                          "(default: scenario, continuous)")
    sim.add_argument("--controller-lib", type=Path, default=None, metavar="PATH",
                     help="run the compiled controller of a library built from "
                          "`dsclab codegen` output (libdsc.so) through casadi.external; "
                          "implies its discretization")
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

    gen = sub.add_parser(
        "codegen", help="generate C code for the controller (and plant, harness)",
        description="Write C99 code generated by CasADi from the same Functions the simulator "
                    "uses: dsc_controller.c/.h (dsc_controller_step, dsc_controller_rhs, "
                    "dsc_controller_info), with --with-plant plant_rhs.c/.h, with --harness "
                    "dsc_reference.c/.h and closed_loop.c (the scenario without disturbance, "
                    "writing a CSV), plus Makefile, CMakeLists.txt and MANIFEST.sha256. "
                    "No heap allocation; the same options give byte-identical files.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    gen.add_argument("--out", type=Path, required=True, metavar="DIR",
                     help="output directory (created if missing)")
    gen.add_argument("--scenario", default="paper", metavar="paper|FILE.toml",
                     help="gains, sample period (simulation.dt), parameters and reference for "
                          "baked constants and the harness")
    gen.add_argument("--gains", choices=("baked", "runtime"), default="baked",
                     help="gains and sample period compiled in, or inputs")
    gen.add_argument("--real", choices=("double", "float"), default="double",
                     help="floating-point type; float also measures float vs double on the "
                          "scenario's run")
    gen.add_argument("--discretization", choices=("euler", "rk4"), default="rk4",
                     help="how dsc_controller_step advances the controller state over h")
    gen.add_argument("--with-plant", action="store_true", help="also plant_rhs.c/.h")
    gen.add_argument("--harness", action="store_true",
                     help="also closed_loop.c and dsc_reference.c/.h (implies --with-plant)")
    gen.add_argument("--force", action="store_true", help="overwrite existing files in DIR")

    ana = sub.add_parser(
        "analyze", help="linearize the closed loop about a straight line: poles, damping",
        description="Linearize the DSC closed loop (error coordinates, CasADi's exact Jacobian, "
                    "compared with control.linearize) about tracking a straight line at "
                    "constant v_r, print poles, damping, natural frequencies and bandwidths, and "
                    "with --out draw the DSC filters (16), (23) against the motor pole and the "
                    "closed-loop bandwidth (filters.png).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    _add_run_options(ana)
    ana.add_argument("--v-r", type=_positive("v_r"), default=0.5, metavar="M_PER_S",
                     help="reference speed of the straight line")
    ana.add_argument("--ahat-frozen", type=_positive("ahat"), nargs=4, default=None,
                     metavar="A", help="freeze the four estimates at these values instead of "
                                       "keeping them as states at their equilibrium")
    ana.add_argument("--out", type=Path, default=None, metavar="DIR",
                     help="also write analysis.txt, analysis.json, filters.png")

    cpx = sub.add_parser(
        "complexity", help="Remark 3 measured: DSC vs backstepping controller size",
        description="Measure the size of the DSC and the backstepping controller at each level "
                    "of the design (kinematics; + robot dynamics; + actuator dynamics): SymPy "
                    "count_ops of x̄2, x̄3, u written in the inputs (and after cse), of "
                    "everything evaluated per call, CasADi n_instructions, lines of generated C "
                    "and time per call of the compiled C.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    cpx.add_argument("--out", type=Path, default=None, metavar="DIR",
                     help="also write complexity.txt, complexity.json, complexity.png to DIR")
    cpx.add_argument("--format", choices=("table", "json"), default="table",
                     help="output format")
    cpx.add_argument("--no-timing", action="store_true",
                     help="skip the compiled-C timing (no compiler needed)")

    from .reporting import add_report_parser
    add_report_parser(sub)
    from .sweep import add_sweep_parser
    add_sweep_parser(sub)
    from .sensitivity import add_sensitivity_parser
    add_sensitivity_parser(sub)
    from .montecarlo import add_montecarlo_parser
    add_montecarlo_parser(sub)
    return parser


def _load_scenario(args) -> Scenario:
    scenario = Scenario.load(args.scenario)
    if getattr(args, "noise", None) is not None:
        scenario = scenario.with_noise(args.noise == "on")
    if getattr(args, "seed", None) is not None:
        scenario = scenario.with_noise(scenario.disturbance.kind != "none", seed=args.seed)
    ctrl = {k: v for k, v in (("kind", getattr(args, "controller", None)),
                              ("adaptation", getattr(args, "adaptation", None))) if v is not None}
    if ctrl:
        scenario = scenario.with_controller(**ctrl)
    changes = {k: getattr(args, k) for k in ("dt", "duration", "integrator", "discretization")
               if getattr(args, k, None) is not None}
    if changes:
        try:
            scenario = scenario.with_simulation(**changes)
        except ScenarioError as exc:  # e.g. --dt larger than --duration
            raise ScenarioError(f"--{exc.field.split('.')[-1]}", exc.expected,
                                changes.get(exc.field.split(".")[-1])) from None
    return scenario


_progress = wants_progress


def _cmd_simulate(args) -> int:
    from .run import run_simulation
    lib = None
    if args.controller_lib is not None:
        from .controller_lib import load_controller_library
        lib = load_controller_library(args.controller_lib)
        if args.discretization is None:
            args.discretization = lib.discretization
    scenario = _load_scenario(args)
    if lib is not None:
        lib.check_scenario(scenario)
    result = run_simulation(scenario, args.out, progress=_progress(args),
                            controller_lib=args.controller_lib)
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


def _cmd_codegen(args) -> int:
    import hashlib

    from ..design.codegen import FileExistsInOutput, render, write
    scenario = Scenario.load(args.scenario)
    if args.out.exists() and not args.out.is_dir():
        print(f"dsclab codegen: error: --out: expected a directory, got the file {args.out}",
              file=sys.stderr)
        return 2
    gen = render(scenario, gains=args.gains, real=args.real,
                 discretization=args.discretization, with_plant=args.with_plant,
                 harness=args.harness)
    try:
        paths = write(gen, args.out, force=args.force)
    except FileExistsInOutput as exc:
        print(f"dsclab codegen: error: --out: {exc}", file=sys.stderr)
        return 2
    o = gen.options
    print(f"dsclab codegen: {len(paths)} files in {args.out} (gains {o['gains']}, {o['real']}, "
          f"{o['discretization']} controller step, h = {scenario.simulation.dt:g} s, scenario "
          f"{scenario.name})")
    lines = gen.lines()
    for name, text in gen.files.items():
        n = f"{lines[name]:5d} lines" if name in lines else " " * 11
        print(f"  {name:18s} {n}  sha256 {hashlib.sha256(text.encode()).hexdigest()[:16]}")
    print(f"  sha256 of all files {gen.sha256} (MANIFEST.sha256)")
    st = gen.stats["step"]
    print(f"  dsc_controller_step: {st['flops']} floating-point operations per call "
          f"({st['transcendental']} transcendental), no heap, no work arrays")
    print(f"  build: make -C {args.out}   or   cmake -S {args.out} -B {args.out}/build && "
          f"cmake --build {args.out}/build")
    if args.real == "float":
        from .cbuild import CompilerMissing, float_error
        try:
            print(float_error(scenario, discretization=args.discretization,
                              gains=args.gains).report())
            print("  (the whole loop runs in float here: plant, reference and controller)")
        except CompilerMissing as exc:
            print(f"  float vs double not measured: {exc}")
    return 0


def _cmd_analyze(args) -> int:
    from .analyze import EquilibriumError, analyze
    scenario = Scenario.load(args.scenario)
    try:
        result = analyze(scenario, v_r=args.v_r, out=args.out,
                         ahat="states" if args.ahat_frozen is None else tuple(args.ahat_frozen))
    except EquilibriumError as exc:
        print(f"dsclab analyze: {exc}", file=sys.stderr)
        return 1
    print(result.report())
    if args.out is not None:
        print(f"wrote {args.out}/analysis.txt, analysis.json, filters.png")
    return 0


def _cmd_sensitivity(args) -> int:
    from .sensitivity import cmd_sensitivity
    return cmd_sensitivity(args)


def _cmd_montecarlo(args) -> int:
    from .montecarlo import cmd_montecarlo
    return cmd_montecarlo(args)


def _cmd_sweep(args) -> int:
    from .sweep import cmd_sweep
    return cmd_sweep(args)


def _cmd_report(args) -> int:
    from .reporting import cmd_report
    return cmd_report(args)


def _cmd_complexity(args) -> int:
    import json as _json

    from .complexity import complexity
    table = complexity(timing=not args.no_timing)
    print(table.to_text() if args.format == "table" else _json.dumps(table.to_dict(), indent=2))
    if args.out is not None:
        for p in table.write(args.out).values():
            print(f"wrote {p}")
    return 0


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
                "check": _cmd_check, "codegen": _cmd_codegen,
                "complexity": _cmd_complexity, "analyze": _cmd_analyze,
                "report": _cmd_report, "sweep": _cmd_sweep,
                "sensitivity": _cmd_sensitivity, "montecarlo": _cmd_montecarlo}[args.command](args)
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
