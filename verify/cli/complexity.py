"""``dsclab complexity``: Remark 3 measured, DSC against backstepping at each design level.

Examples
--------
>>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest="command")
>>> a = add_parser(sub).parse_args(["--no-timing", "--format", "json"])
>>> a.no_timing, a.format
(True, 'json')
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ...design.outdir import prepare_output_dir

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    """Add this subcommand to the subparsers ``sub`` of ``dsclab``; returns its parser."""
    cpx = sub.add_parser(
        "complexity", help="Remark 3 measured: DSC vs backstepping controller size",
        description="Measure the size of the DSC and the backstepping controller at each level "
                    "of the design (kinematics; + robot dynamics; + actuator dynamics): SymPy "
                    "count_ops of x̄2, x̄3, u written in the inputs (and after cse), of "
                    "everything evaluated per call, CasADi n_instructions, lines of generated C "
                    "and time per call of the compiled C.")
    cpx.add_argument("--out", type=Path, default=None, metavar="DIR",
                     help="also write complexity.txt, complexity.json, complexity.png to DIR")
    cpx.add_argument("--format", choices=("table", "json"), default="table",
                     help="output format")
    cpx.add_argument("--no-timing", action="store_true",
                     help="skip the compiled-C timing (no compiler needed)")
    return cpx


def run(args) -> int:
    """Run the subcommand for parsed ``args``; returns the exit status."""
    import json as _json

    from ..studies.complexity import complexity
    if args.out is not None:   # claimed before the work: a bad --out costs nothing
        prepare_output_dir(args.out)
    table = complexity(timing=not args.no_timing)
    print(table.to_text() if args.format == "table" else _json.dumps(table.to_dict(), indent=2))
    if args.out is not None:
        for p in table.write(args.out).values():
            print(f"wrote {p}")
    return 0
