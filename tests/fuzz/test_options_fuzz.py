"""Fuzz the options of every ``dsclab`` subcommand (issue 12, item 8).

Each case takes a cheap valid command line (the 0.05 s scenario, one worker,
two runs) and changes one option to a bad value: empty, NaN, ±inf, negative,
zero, overflowing, non-numeric, unknown choices, malformed specs (``--vary
k1=``, ``--vary k1=log:0:1:3``, ``--scheduler garbage:::``, ``--spread
120%``, ``--only nosuchcheck``), a missing value, an unknown option, paths
that are files, contain NUL or are too long.  Commands whose valid run is long
(check, complexity, report, paper, analyze) get only inputs that must be
refused before the work; ``slow`` adds one cheap valid run of those.
"""

from __future__ import annotations

import contextlib
import io
import random

import pytest

from .cases import SEED, base_text, option_cases
from .harness import Case

#: Cases of the unmarked (fast) part; the rest run under the ``slow`` marker.
N_FAST = 260

#: Commands whose valid run costs seconds to minutes (analyze compiles for ~1 min; guarantee
#: and tune compile their closed-loop, IPOPT and gradient libraries on a cold cache).
EXPENSIVE = ("analyze", "montecarlo", "sensitivity", "guarantee", "tune", "sample-rate", "antiwindup")
#: Accepted command lines of EXPENSIVE commands kept (seeded sample, slow part) per command.
N_EXPENSIVE_VALID = 1


def _parses(case: Case) -> bool:
    """Whether argparse accepts the argv (then an EXPENSIVE command would do its work)."""
    from dsclab.verify.cli import build_parser
    argv = [a.replace("{dir}", "d").replace("{scenario}", "s.toml") for a in case.argv]
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        try:
            build_parser().parse_args(argv)
        except SystemExit:
            return False
    return True


_ALL = option_cases()
_CHEAP = [c for c in _ALL if not (c.argv and c.argv[0] in EXPENSIVE and _parses(c))]
_EXPENSIVE_VALID = [c for cmd in EXPENSIVE for c in random.Random(SEED).sample(
    [c for c in _ALL if c.argv and c.argv[0] == cmd and c not in _CHEAP],
    N_EXPENSIVE_VALID)]
_FAST_IDS = {c.id for c in random.Random(SEED + 1).sample(_CHEAP, N_FAST)}
_FAST = [c for c in _CHEAP if c.id in _FAST_IDS]
_SLOW = [c for c in _CHEAP if c.id not in _FAST_IDS] + [
    Case(c.id, c.argv, c.scenario, 240.0, c.expect, c.note, c.files) for c in _EXPENSIVE_VALID]


@pytest.mark.parametrize("case", _FAST, ids=lambda c: c.id)
def test_option(case, fuzz, no_figures):
    fuzz(case, part="fast")


@pytest.mark.slow
@pytest.mark.parametrize("case", _SLOW, ids=lambda c: c.id)
def test_option_slow(case, fuzz, no_figures):
    fuzz(case, part="slow")


_VALID = [
    Case("valid-simulate-figures", ("simulate", "--scenario", "{scenario}", "--out", "{dir}/out",
                                    "--progress", "off"), base_text(), timeout=60),
    # no valid `paper` here: the main job takes minutes whatever the scenario (the check,
    # the 600 s Remark 6 study, the report); its steps on a short scenario are in
    # tests/verify/test_paper.py, and its refusals are fuzzed above
    Case("valid-analyze", ("analyze", "--scenario", "{scenario}", "--out", "{dir}/out"),
         base_text(), timeout=120),
    Case("valid-check-one", ("check", "--only", "eq36", "--format", "json", "--out",
                             "{dir}/check.json"), timeout=120),
    Case("valid-check-out-is-dir", ("check", "--only", "eq36", "--out", "{dir}"), timeout=120),
    Case("valid-sensitivity-local", ("sensitivity", "--scenario", "{scenario}", "--t0", "0",
                                     "--workers", "1", "--out", "{dir}/out"), base_text(),
         timeout=120),
    Case("valid-sweep-plots", ("sweep", "--scenario", "{scenario}", "--vary", "k1=2,3",
                               "--vary", "k2=2,3", "--grid", "--workers", "1", "--out",
                               "{dir}/out"), base_text(), timeout=120),
    Case("valid-codegen-float", ("codegen", "--scenario", "{scenario}", "--real", "float",
                                 "--out", "{dir}/out"), base_text(), timeout=180),
    Case("report-out-is-file", ("report", "--scenario", "{scenario}", "--out", "{dir}/afile"),
         base_text(), timeout=60, files=(("afile", b"x\n"),),
         note="must be refused before the notebook runs"),
]


@pytest.mark.slow
@pytest.mark.parametrize("case", _VALID, ids=lambda c: c.id)
def test_valid_run_per_command(case, fuzz):
    """One cheap valid run of each command (real figures), and output refusals after work."""
    fuzz(case, part="slow")
