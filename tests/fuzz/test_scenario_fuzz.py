"""Fuzz ``dsclab simulate --scenario FILE`` over mutated scenario files (issue 12, item 8).

Every case is a mutation of the shipped paper scenario shortened to 0.05 s:
each field set to each kind of bad value, fields deleted, unknown keys, wrong
array lengths, broken reference segments, contradictory combinations, and
faults of the file itself (empty, binary, not UTF-8, duplicate keys, deep
nesting, huge integers).  The unmarked part is a seeded sample; ``slow`` runs
every other case, the random multi-mutation scenarios, the hostile names with
real figures and the broken files through every command that loads one.
"""

from __future__ import annotations

import random

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from .cases import (
    SEED,
    base_document,
    loader_cases_for_every_command,
    random_scenario_cases,
    scenario_cases,
)
from .harness import Case

#: Cases of the unmarked (fast) part; the rest run under the ``slow`` marker.
N_FAST = 220
N_FAST_RANDOM = 30
N_SLOW_RANDOM = 80
#: Single-mutation cases of the slow part (a seeded sample of the rest; None: all of them).
N_SLOW = 350

_ALL = [c for c in scenario_cases() if not c.id.startswith("str-")]
_FAST_IDS = {c.id for c in random.Random(SEED).sample(_ALL, N_FAST)} | {"scenario-valid"}
_FAST_IDS -= {"segments-many"}
_FAST = [c for c in _ALL if c.id in _FAST_IDS]
_REST = [c for c in _ALL if c.id not in _FAST_IDS]
_SLOW_IDS = ({c.id for c in random.Random(SEED + 2).sample(_REST, N_SLOW)} if N_SLOW is not None
             else {c.id for c in _REST}) | {c.id for c in _REST if not c.id.startswith("num-")}
_SLOW = [c for c in _REST if c.id in _SLOW_IDS]
_NAMES = [c for c in scenario_cases() if c.id.startswith("str-name-")]
_OTHER_STRINGS = [c for c in scenario_cases() if c.id.startswith("str-")
                  and not c.id.startswith("str-name-")]
_RANDOM = random_scenario_cases(N_FAST_RANDOM + N_SLOW_RANDOM)


@pytest.mark.parametrize("case", _FAST + _RANDOM[:N_FAST_RANDOM], ids=lambda c: c.id)
def test_scenario_mutation(case, fuzz, no_figures):
    fuzz(case, part="fast")


@pytest.mark.slow
@pytest.mark.parametrize("case", _SLOW + _RANDOM[N_FAST_RANDOM:] + _OTHER_STRINGS,
                         ids=lambda c: c.id)
def test_scenario_mutation_slow(case, fuzz, no_figures):
    fuzz(case, part="slow")


@pytest.mark.slow
@pytest.mark.parametrize("case", _NAMES, ids=lambda c: c.id)
def test_hostile_name_with_figures(case, fuzz):
    """Names reach the figure titles: drawn for real (mathtext, control characters)."""
    fuzz(case, part="slow")


@pytest.mark.slow
@pytest.mark.parametrize("case", loader_cases_for_every_command(), ids=lambda c: c.id)
def test_broken_scenario_through_every_command(case, fuzz):
    fuzz(case, part="slow")


# -- hypothesis: arbitrary TOML values at arbitrary places of the document ----------------
_LEAVES = (st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True)
           | st.text(max_size=20) | st.datetimes())
_VALUES = st.recursive(_LEAVES.filter(lambda v: v is not None),
                       lambda inner: st.lists(inner, max_size=4)
                       | st.dictionaries(st.text(min_size=1, max_size=8), inner, max_size=3),
                       max_leaves=8)
_TABLES = ("physical", "gains", "initial", "disturbance", "simulation", "controller")


def _paths():
    doc = base_document()
    work = {("simulation", "dt"), ("simulation", "duration"), ("disturbance", "hold")}
    out = [(t, k) for t in _TABLES for k in doc[t] if (t, k) not in work]
    # reference segments are left out: each valid schedule compiles anew (seconds)
    return out + [("name",), ("description",), ("initial", "x2f"), ("initial", "x3f"),
                  ("figure_time_offset",)]


@pytest.mark.slow
@settings(derandomize=True, max_examples=80, deadline=None, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(changes=st.lists(st.tuples(st.sampled_from(_paths()), _VALUES), min_size=1, max_size=3))
def test_hypothesis_scenario_values(changes, fuzz, no_figures):
    """Seeded (derandomized) property: any value anywhere keeps the exit contract."""
    import tomli_w
    doc = base_document()
    for path, value in changes:
        where = doc
        for p in path[:-1]:
            where = where[p]
        where[path[-1]] = value
    try:
        body = tomli_w.dumps(doc).encode()
    except (TypeError, ValueError):
        return      # not representable as TOML (e.g. a mixed array tomli_w refuses)
    name = "hyp-" + "-".join(".".join(map(str, p)) for p, _ in changes)
    fuzz(Case(name, ("simulate", "--scenario", "{scenario}", "--out", "{dir}/out",
                     "--progress", "off"), body), part="slow")
