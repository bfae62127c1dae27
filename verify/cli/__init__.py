"""The ``dsclab`` command line: one module per subcommand, each an ``add_parser(sub)`` and a ``run(args)``.

Every bad input (unknown option, malformed value, invalid scenario file, work
above a budget, an output location that cannot be used) is reported in one
line naming the option or field, with exit status 2 and no traceback.  A run
that diverges, or whose integrator fails, exits with status 1 and says when,
which signal (or solver message) and what to try.

Exit statuses (:data:`EXIT_STATUSES`): 0 done; 1 the run diverged, the
integrator failed, or a check or study found a failure; 2 bad input or
unusable output location; 3 an internal error (a bug: the one line says so,
``DSCLAB_TRACEBACK=1`` shows the traceback); 130 interrupted; 141 the output
pipe was closed (``dsclab ... | head``).  A subcommand's parser is ``dsclab.verify.cli.NAME``,
its library function is in ``dsclab.verify.studies`` / ``.report`` / ``.paper``
/ ``.run``, and its tests are ``tests/verify/cli/test_NAME.py`` beside those of
the library module.

Examples
--------
>>> main(["--version"])  # doctest: +ELLIPSIS
dsclab ...
0
>>> COMMANDS[:3]
('simulate', 'paper', 'check')
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings
from importlib import metadata
from typing import Sequence

from ...design.errors import DsclabWarning, OutputError, ScenarioError
from ..sim.errors import DivergenceError, IntegratorError
from .args import Parser

__all__ = ["main", "build_parser", "COMMANDS", "EXIT_STATUSES"]

#: Exit status → meaning, as ``dsclab --help`` and README state them.
EXIT_STATUSES = {0: "done", 1: "diverged, integrator failed, or a check/study found a failure",
                 2: "bad input or unusable output location (one line naming it)",
                 3: "internal error (a bug; DSCLAB_TRACEBACK=1 shows the traceback)",
                 130: "interrupted", 141: "output pipe closed"}

#: The subcommands, in the order ``dsclab --help`` lists them; each is the module of that name.
COMMANDS = ("simulate", "paper", "check", "codegen", "analyze", "complexity", "report", "sweep",
            "sensitivity", "montecarlo", "guarantee", "tune", "fit", "sample-rate", "antiwindup")

_EPILOG = """\
examples:
  dsclab paper --out out/paper            reproduce Section IV (Fig. 2, Fig. 3) of the paper
  dsclab simulate --noise off --out out/run
  dsclab simulate --scenario examples/my_robot.toml --integrator cvodes --dt 0.0005 --out out/mine
  dsclab simulate --controller backstepping --out out/bs
  dsclab check                            machine-check every step of the derivation
  dsclab check --only eq36 remark4 --format json
  dsclab codegen --out out/c --harness --with-plant && make -C out/c
  dsclab simulate --noise off --controller-lib out/c/libdsc.so --out out/c-run
  dsclab complexity --out out/complexity  Remark 3: DSC vs backstepping, measured
  dsclab analyze --out out/analysis       poles where the run gets to (--point sigma-equilibrium)
  dsclab report --out out/report          the derivation as a notebook and an HTML page
  dsclab sweep --vary k1=1:5:9 --vary tau2=log:0.002:0.05:7 --out out/sweep
  dsclab sweep --vary k1=log:1.5:6:10 --vary k2=log:1.5:6:10 --grid --seeds 3
  dsclab sweep ... --resume               finish a killed sweep (same options)
  dsclab sensitivity --method local       d ln J / d ln p for every gain (reverse-mode AD)
  dsclab sensitivity --method sobol --n 64
  dsclab montecarlo --n 200 --spread 20%  robustness to the physical parameters
  dsclab guarantee --scenario paper       Theorem 1 in numbers: zeta, epsilon, V(0), the bound vs the run
  dsclab tune --all --out out/tune        gains designed with exact gradients (IPOPT / L-BFGS-B)
  dsclab tune --certified                 gains for which Theorem 1 says something
  dsclab fit --out out/fit                infer delta1, delta2, x2f(0), ... from Fig. 2 and Fig. 3
  dsclab fit --release gamma4=20%         does one misprinted constant explain the rest?
  dsclab simulate --scenario figure8      a figure-8 (lemniscate); also waypoints, or your own path
  dsclab sample-rate --scenario paper     the slowest controller rate within 1.5 x the continuous error
  dsclab antiwindup --u-max 12 24         u_max 12 V / 24 V: tracking with and without frozen adaptation
  dsclab simulate --help                  options of one command

exit status: 0 done, 1 diverged / integrator failed / a check failed, 2 bad input
  (one line naming the field or option), 3 internal error, 130 interrupted,
  141 output pipe closed
"""


def _command(name: str):
    return importlib.import_module(f"{__name__}.{name.replace('-', '_')}")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``dsclab`` (see the epilog for the subcommands)."""
    parser = Parser(
        prog="dsclab",
        description="dsclab: design, check, simulate and generate code for the adaptive "
                    "dynamic-surface controller of Park, Yoo, Park & Choi (2010) for "
                    "electrically driven nonholonomic mobile robots.",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)

    for name in COMMANDS:
        _command(name).add_parser(sub)
    return parser


def _one_line_warnings(default):
    """``warnings.showwarning`` that prints dsclab's own warnings as one ``dsclab: warning:`` line."""
    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, DsclabWarning):
            text = " ".join(str(message).split())
            print(f"dsclab: warning: {text}", file=file if file is not None else sys.stderr)
        else:
            default(message, category, filename, lineno, file, line)
    return show


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``dsclab`` console script; returns the exit status (:data:`EXIT_STATUSES`).

    dsclab's own warnings (:class:`~dsclab.design.errors.DsclabWarning`) are printed
    as one ``dsclab: warning: ...`` line each.
    """
    default = warnings.showwarning
    warnings.showwarning = _one_line_warnings(default)
    try:
        return _main(argv)
    except BrokenPipeError:
        # the reader went away (``dsclab ... | head``): no traceback, no second error at exit
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 141
    finally:
        warnings.showwarning = default


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        print(f"dsclab {metadata.version('dsclab')}")
        return 0
    if args.command is None:
        print("dsclab: error: a command is required (one of: " + ", ".join(COMMANDS)
              + "; dsclab --help describes them)", file=sys.stderr)
        return 2
    name = f"dsclab {args.command}"
    try:
        from ..sim.budget import limits
        with limits(max_memory=getattr(args, "max_memory", None),
                    max_runs=getattr(args, "max_runs", None),
                    max_seconds=getattr(args, "max_time", None)):
            return _command(args.command).run(args)
    except ScenarioError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2
    except (DivergenceError, IntegratorError) as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        raise
    except OutputError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # the file system refused something: name the path, no traceback
        where = exc.filename if exc.filename is not None else ""
        what = exc.strerror or str(exc)
        print(f"{name}: error: {where}{': ' if where else ''}{what}", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: one line, the traceback on request
        if os.environ.get("DSCLAB_TRACEBACK"):
            raise
        msg = " ".join(str(exc).split())[:300]
        print(f"{name}: internal error: {type(exc).__name__}: {msg} (a bug in dsclab; "
              "DSCLAB_TRACEBACK=1 shows the traceback)", file=sys.stderr)
        return 3
