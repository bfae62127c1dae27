"""``dsclab check``: the registry of derivation checks, compared with the reviewed expected results.

Exit status 0 when every check gives exactly its recorded result (verdict,
condition, corrected form, counterexample; ``symbolic/expected.toml``), 1 when
any differs, 2 on bad input (an unknown ``--only`` id, a malformed expected
file). ``--write-expected FILE`` writes the expected file for the current
results instead, for a developer to review as a diff.  ``--scenario`` adds
Theorem 1 evaluated for one scenario (:mod:`dsclab.verify.studies.theorem1`).

Examples
--------
>>> p = argparse.ArgumentParser(); sub = p.add_subparsers(dest="command")
>>> add_parser(sub).parse_args(["--only", "eq36", "remark4"]).only
['eq36', 'remark4']
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ...design.outdir import prepare_output_file
from .args import wants_progress

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    """Add this subcommand to the subparsers ``sub`` of ``dsclab``; returns its parser."""
    chk = sub.add_parser(
        "check", help="machine-check every step of the paper's derivation",
        description="Run the registry of checks, one per claim of the paper (equations, "
                    "remarks, assumptions, the Property, Section IV's units), and print "
                    "id, verdict (holds / holds if / refuted / numeric only / misprint), "
                    "time, claim, method and evidence. Each result is compared with its "
                    "record in the reviewed expected file: the verdict, the condition and "
                    "the corrected form (by symbolic equivalence) and the counterexample "
                    "(by its numbers, and by re-evaluating the claim there). Exit status 0 "
                    "when nothing differs, 1 when anything does (printed as expected vs "
                    "got), 2 on bad input (an unknown id, a malformed expected file).")
    chk.add_argument("--only", nargs="+", metavar="ID", default=None,
                     help="run only these check ids (e.g. eq36 remark4)")
    chk.add_argument("--format", choices=("table", "json"), default="table",
                     help="output format")
    chk.add_argument("--out", type=Path, default=None, metavar="FILE",
                     help="also write the output to FILE")
    chk.add_argument("--expected", type=Path, default=None, metavar="FILE",
                     help="compare with this expected file instead of the shipped one "
                          "(symbolic/expected.toml)")
    chk.add_argument("--write-expected", type=Path, default=None, metavar="FILE",
                     help="run the checks and write an expected file for their current "
                          "results to FILE (with --only: those checks only), to review as a "
                          "diff against the shipped one; nothing is compared")
    chk.add_argument("--scenario", default=None, metavar="paper|FILE.toml",
                     help="also evaluate Theorem 1 for this scenario (a built-in name or a "
                          "TOML file), after the table: V(0) term by term, the threshold mu* "
                          "of eq38-p1p2, the largest zeta and smallest epsilon of (39), and "
                          "whether a level mu with V(0) <= mu < mu* and 2 zeta (mu - V_p) > "
                          "epsilon exists; its verdict does not change the exit status")
    chk.add_argument("--no-cache", dest="cache", action="store_false",
                     help="run every check, ignoring the results cached by an earlier run "
                          "with the same symbolic source (the new results are cached)")
    chk.add_argument("--progress", choices=("auto", "on", "off"), default="auto",
                     help="name each check on stderr as it starts (auto = when stderr is a "
                          "terminal)")
    return chk


def _stderr_progress(spec) -> None:  # pragma: no cover - interactive only
    print(f"  checking {spec.id} ...", file=sys.stderr, flush=True)


def run(args) -> int:
    """Run the subcommand for parsed ``args``; returns the exit status."""
    from ..studies.checks import ExpectedFileError, UnknownCheckError, run_checks, write_expected
    for target in (args.out, args.write_expected):
        if target is not None:   # claimed before the checks run: a bad path costs nothing
            prepare_output_file(target)
    scenario = None
    if args.scenario is not None:
        if args.write_expected is not None:
            print("dsclab check: error: --scenario: cannot be combined with --write-expected "
                  "(a scenario's verdict is not an expected result)", file=sys.stderr)
            return 2
        from ...design.scenario import Scenario
        scenario = Scenario.load(args.scenario)   # a bad scenario fails before the checks run
    try:
        report = run_checks(only=args.only, expected=args.expected,
                            compared=args.write_expected is None, cache=args.cache,
                            progress=_stderr_progress if wants_progress(args) else None)
    except UnknownCheckError as exc:
        print(f"dsclab check: error: --only: {exc}", file=sys.stderr)
        return 2
    except ExpectedFileError as exc:
        print(f"dsclab check: error: {exc}", file=sys.stderr)
        return 2
    if args.write_expected is not None:
        try:
            problems = write_expected(args.write_expected, report.results)
        except ExpectedFileError as exc:
            print(f"dsclab check: error: --write-expected: {exc}", file=sys.stderr)
            return 2
        print(f"wrote the expected results of {len(report.results)} checks to "
              f"{args.write_expected}; review the diff against the shipped file")
        for d in problems:   # the file read back does not reproduce a result exactly
            print(f"dsclab check: warning: round trip: {d}", file=sys.stderr)
        return 1 if problems else 0
    if scenario is None:
        text = report.to_json() if args.format == "json" else report.to_table()
    else:
        from ..studies.theorem1 import theorem1_for_scenario
        theorem = theorem1_for_scenario(scenario)
        if args.format == "json":
            text = json.dumps({**report.to_dict(), "theorem1": theorem.to_dict()}, indent=2,
                              ensure_ascii=False)
        else:
            text = report.to_table() + "\n\n" + theorem.to_table()
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n", encoding="utf-8")
    return 0 if report.ok else 1
