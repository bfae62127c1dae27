"""``dsclab check``: every registered check gives its recorded verdict; the CLI and formats."""


import pytest
from dsclab.symbolic.checking import REGISTRY, Verdict, run_check
from dsclab.verify.studies.checks import (
    CHECK_MODULES,
    UnknownCheckError,
    registry,
    run_checks,
)

REG = registry()


def test_registry_covers_the_issue_list():
    """The claims the issue asks for are all registered (ids carry the paper's numbers)."""
    needed = {"eq6", "eq7", "eq8", "property-M", "eq2-lagrange", "eq11", "eq13", "eq36-sin",
              "eq18", "eq19", "eq19-bound", "eq25", "remark2", "eq30", "eq31", "eq32-Xi1",
              "eq32-Xi2", "eq36", "eq37", "eq37-young", "eq37-cs", "eq38", "eq39-young",
              "eq39-gains", "eq39-zeta", "eq39-sets", "remark4", "assumption3", "section4-units"}
    assert needed <= set(REG)
    assert all(s.func.__name__ == "check_" + s.id.replace("-", "_") for s in REG.values())


@pytest.mark.parametrize("cid", list(REG))
def test_every_check_gives_its_recorded_verdict(cid):
    result = run_check(REG[cid])
    assert result.verdict == REG[cid].expect, result.evidence
    if result.verdict == Verdict.HOLDS_IF:
        assert result.condition, "a 'holds if' must name its condition"
    if result.verdict == Verdict.REFUTED:
        assert result.counterexample, "a 'refuted' must carry a counterexample"
    if result.verdict == Verdict.MISPRINT:
        assert result.corrected, "a 'misprint' must print the corrected form"


def test_the_paper_is_not_reported_flawless():
    kinds = {s.expect for s in REG.values()}
    assert {Verdict.HOLDS, Verdict.HOLDS_IF, Verdict.REFUTED, Verdict.MISPRINT} <= kinds


def test_check_modules_are_importable_and_each_registers_something():
    import importlib
    owners = {s.func.__module__ for s in REG.values()}
    for name in CHECK_MODULES:
        importlib.import_module(name)
        assert name in owners, f"{name} registers no check"


def test_unknown_id_lists_the_valid_ones():
    with pytest.raises(UnknownCheckError) as info:
        run_checks(only=["eq11", "eq99"])
    assert "eq99" in str(info.value) and "eq36" in str(info.value)


def test_a_changed_expectation_flips_the_exit_code(monkeypatch):
    spec = REGISTRY["eq25"]
    monkeypatch.setitem(REGISTRY, "eq25", spec.__class__(**{**spec.__dict__,
                                                            "expect": Verdict.REFUTED}))
    report = run_checks(only=["eq25"])
    assert not report.ok and [r.id for r in report.unexpected] == ["eq25"]
