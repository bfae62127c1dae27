"""``dsclab simulate``: one closed-loop run of a scenario, its trace, summary and figures.

Examples
--------
>>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest="command")
>>> a = add_parser(sub).parse_args(["--noise", "off", "--dt", "0.002"])
>>> a.noise, a.dt, str(a.out)
('off', 0.002, 'out/simulate')
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ...design.errors import ScenarioError
from ...design.scenario import Scenario
from .args import (add_run_options, check_scenario_reference, nonneg_int, positive_float,
                   wants_progress)

__all__ = ["add_parser", "run", "load_scenario"]


def add_parser(sub) -> argparse.ArgumentParser:
    """Add this subcommand to the subparsers ``sub`` of ``dsclab``; returns its parser."""
    sim = sub.add_parser(
        "simulate", help="run one closed-loop simulation and draw Fig. 2 / Fig. 3",
        description="Simulate the closed loop (robot kinematics, dynamics, DC motors, DSC "
                    "controller, reference robot) of a scenario. Writes DIR/trace.npz, "
                    "DIR/summary.json, DIR/fig2.png and DIR/fig3.png (with the paper's "
                    "digitized curves overlaid when the scenario tracks the paper's reference "
                    "from the paper's initial posture and reference pose, whatever its gains, "
                    "noise, integrator or other initial values; drawn at t + the scenario's "
                    "figure_time_offset).")
    add_run_options(sim)
    sim.add_argument("--noise", choices=("on", "off"), default=None,
                     help="disturbance torque on or off (default: as in the scenario)")
    sim.add_argument("--seed", type=nonneg_int("seed"), default=None,
                     help="disturbance seed (default: as in the scenario)")
    sim.add_argument("--dt", type=positive_float("dt"), default=None,
                     help="integration step in s (default: scenario, 0.001 for the paper)")
    sim.add_argument("--duration", type=positive_float("duration"), default=None,
                     help="simulated time in s (default: scenario, 60 for the paper)")
    sim.add_argument("--integrator", choices=("auto", "rk4", "euler", "adaptive", "cvodes"),
                     default=None,
                     help="fixed-step compiled RK4 at --dt, explicit (first-order) Euler at "
                          "--dt, compiled Dormand-Prince 5(4) with "
                          "the scenario's rtol/atol (sampled every --dt), CasADi's implicit "
                          "cvodes for stiff gain sets, or auto: adaptive with the disturbance "
                          "off, rk4 with it on (default: scenario)")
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
    return sim


def load_scenario(args) -> Scenario:
    """The scenario of ``--scenario`` with the run options of the command line applied.

    A path reference is then checked over the run's duration
    (:func:`~dsclab.verify.cli.args.check_scenario_reference`: exit 2 when it
    fails Assumption 3 along the path, a warning with ``--allow``).
    """
    scenario = Scenario.load(args.scenario)
    if getattr(args, "noise", None) is not None:
        scenario = scenario.with_noise(args.noise == "on")
    if getattr(args, "seed", None) is not None:
        try:
            scenario = scenario.with_noise(scenario.disturbance.kind != "none", seed=args.seed)
        except ScenarioError as exc:   # e.g. a seed beyond the generator's range
            raise ScenarioError("--seed", exc.expected, args.seed) from None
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
            if not exc.field.startswith("simulation."):   # e.g. a reference ending earlier
                raise
            raise ScenarioError(f"--{exc.field.split('.')[-1]}", exc.expected,
                                changes.get(exc.field.split(".")[-1])) from None
    return check_scenario_reference(scenario, args)


def run(args) -> int:
    """Run the subcommand for parsed ``args``; returns the exit status."""
    from ..run import run_simulation
    lib = None
    if args.controller_lib is not None:
        from ..sim.controller_lib import load_controller_library
        lib = load_controller_library(args.controller_lib)
        if args.discretization is None:
            args.discretization = lib.discretization
    scenario = load_scenario(args)
    if lib is not None:
        lib.check_scenario(scenario)
    result = run_simulation(scenario, args.out, progress=wants_progress(args),
                            controller_lib=args.controller_lib)
    print(result.report())
    return 0
