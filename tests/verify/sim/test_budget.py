"""Tests of :mod:`dsclab.verify.sim.budget`: estimates refused before any allocation, limits()."""

from __future__ import annotations

import contextvars
import dataclasses

import numpy as np
import pytest

from dsclab.design.errors import BudgetError, ScenarioError
from dsclab.design.scenario import Scenario
from dsclab.verify.sim import budget
from dsclab.verify.sim.budget import (
    MAX_MEMORY,
    MAX_RUNS,
    check_gradient,
    check_memory,
    check_runs,
    check_study,
    check_trace,
    check_window,
    current,
    limits,
    n_steps,
    parse_seconds,
    parse_size,
)


def _held_paper() -> Scenario:
    """The paper's scenario with its schedule held after 60 s, so any duration is covered."""
    s = Scenario.load("paper")
    return s.replace(reference=dataclasses.replace(s.reference, hold_last=True))


@pytest.fixture
def no_allocation(monkeypatch):
    """Make np.arange / np.empty / np.zeros fail: a check that passes them allocated too late."""
    def refuse(*args, **kwargs):
        raise AssertionError("allocated before the budget check")
    for name in ("arange", "empty", "zeros", "full"):
        monkeypatch.setattr(np, name, refuse)


def test_defaults_are_documented_constants():
    assert current().max_memory == MAX_MEMORY == 2 * 2**30
    assert current().max_runs == MAX_RUNS


def test_limits_sets_and_restores():
    with limits(max_memory=1024, max_runs=3) as b:
        assert (b.max_memory, current().max_runs) == (1024, 3)
        with limits(max_runs=5):
            assert (current().max_memory, current().max_runs) == (1024, 5)
        assert current().max_runs == 3
    assert current() == budget.Budget()


def test_limits_is_context_local():
    with limits(max_runs=7):
        inside = contextvars.copy_context()
    assert inside.run(lambda: current().max_runs) == 7
    assert current().max_runs == MAX_RUNS


@pytest.mark.parametrize("bad", [0, -1, float("nan"), float("inf"), True, "2G"])
def test_limits_refuse_nonsense(bad):
    with pytest.raises(ScenarioError, match="max_memory"):
        with limits(max_memory=bad):
            pass


@pytest.mark.parametrize("text, value", [
    ("2G", 2 * 2**30), ("512M", 512 * 2**20), ("1.5GiB", 3 * 2**29), ("64k", 65536),
    ("4096", 4096), ("1 TB", 2**40), ("2g", 2 * 2**30),
])
def test_parse_size(text, value):
    assert parse_size(text) == value


@pytest.mark.parametrize("text", ["", "lots", "-1G", "0", "1e400", "nan", "2X", "1.2.3M",
                                  "9" * 5000])
def test_parse_size_refuses_in_one_line(text):
    with pytest.raises(ValueError) as info:
        parse_size(text)
    assert len(str(info.value).splitlines()) == 1


@pytest.mark.parametrize("text, value", [("90", 90.0), ("90s", 90.0), ("30m", 1800.0),
                                         ("2h", 7200.0), ("1.5 h", 5400.0)])
def test_parse_seconds(text, value):
    assert parse_seconds(text) == value


def test_absurd_step_counts_are_refused_without_overflow():
    with pytest.raises(ScenarioError, match="simulation.dt"):
        n_steps(1e300, 1e-300)
    assert n_steps(60.0, 1e-3) == 60000


def test_trace_refused_before_allocation(no_allocation):
    s = _held_paper().with_simulation(duration=1e12)
    with pytest.raises(BudgetError) as info:
        check_trace(s)
    msg = str(info.value)
    assert "--duration" in msg and "--max-memory raises the budget" in msg
    assert len(msg.splitlines()) == 1


def test_trace_estimate_counts_steps_rows_and_bytes():
    s = Scenario.load("paper").with_simulation(duration=1.0)   # 1001 samples
    need = 1001 * budget.TRACE_ROWS * 8
    with limits(max_memory=need):
        assert check_trace(s) == 1000
    with limits(max_memory=need - 1), pytest.raises(BudgetError, match="a trace"):
        check_trace(s)


def test_time_budget_refuses_a_run_of_hours():
    s = _held_paper().with_simulation(integrator="cvodes", duration=3000.0)
    with limits(max_memory=2**40):
        assert check_trace(s) == 3_000_000    # about 50 min of cvodes: within the hour
    with limits(max_memory=2**40, max_seconds=60):
        with pytest.raises(BudgetError, match=r"got about 50 min .*; --max-time raises"):
            check_trace(s)
    with limits(max_memory=2**40), pytest.raises(BudgetError, match=r"got about 1.67 h"):
        check_trace(s.with_simulation(duration=6000.0))   # hours: refused by default


def test_runs_and_study_budgets(no_allocation):
    s = Scenario.load("paper")
    with pytest.raises(BudgetError, match="--max-runs"):
        check_runs(MAX_RUNS + 1, field="--n")
    with pytest.raises(BudgetError, match="--n: expected at most"):
        check_study(s, 1e9, field="--n")
    with limits(max_runs=10**9, max_seconds=1e9):
        with pytest.raises(BudgetError, match="--max-memory"):   # inputs of 1e6 runs at once
            check_study(s, 1e9, field="--n", parallel=10**6)
    assert check_study(s, 10, field="--n") == 60000


def test_memory_refuses_nan():
    with pytest.raises(BudgetError):
        check_memory(float("nan"), field="x", what="y")


def test_gradient_budget():
    s = Scenario.load("paper")
    assert check_gradient(s, blocks=2) == 60000
    with limits(max_memory=2**20), pytest.raises(BudgetError, match="gradient"):
        check_gradient(s, blocks=2)


@pytest.mark.parametrize("t0, ok", [(0.0, True), (4.999, True), (4.9995, False), (5.0, False),
                                    (8.0, False)])
def test_window_needs_two_samples(t0, ok):
    if ok:
        assert check_window(5.0, t0, 1e-3, field="--t0") == t0
    else:
        with pytest.raises(ScenarioError, match="^--t0: "):
            check_window(5.0, t0, 1e-3, field="--t0")


def test_noise_table_counts_against_the_budget(no_allocation):
    s = Scenario.load("paper").with_simulation(duration=1.0)
    tiny = s.replace(disturbance=s.disturbance.__class__(hold=1e-10))   # 1e10 draws
    with pytest.raises(BudgetError, match="^disturbance.hold, simulation.duration .*noise draws"):
        check_trace(tiny)
    with pytest.raises(ScenarioError, match="^disturbance.hold: .*2\\*\\*53"):
        s.replace(disturbance=s.disturbance.__class__(hold=1e-300))


def test_counts_beyond_the_float_range_are_one_line():
    with pytest.raises(BudgetError, match="more than 1e308 .401 digits"):
        check_runs(10**400, field="--n")


def test_euler_runs_are_costed_as_euler():
    """A compiled Euler step costs about half an RK4 step: a budget between the two
    estimates passes the Euler run and refuses the RK4 run of the same length."""
    s = _held_paper().with_simulation(duration=1000.0)      # 1e6 steps of 1 ms
    euler, rk4 = (s.with_simulation(integrator=name) for name in ("euler", "rk4"))
    assert budget.SECONDS_PER_STEP["euler"] < budget.SECONDS_PER_STEP["rk4"]
    between = 1e6 * (budget.SECONDS_PER_STEP["euler"] + budget.SECONDS_PER_STEP["rk4"]) / 2
    with limits(max_seconds=between):
        assert check_trace(euler) == 1_000_000
        with pytest.raises(BudgetError, match=r"with rk4"):
            check_trace(rk4)
    with limits(max_seconds=between / 2), pytest.raises(BudgetError, match=r"3e-06 s with euler"):
        check_trace(euler)
