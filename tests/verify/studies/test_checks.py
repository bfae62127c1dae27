"""``dsclab check``: every registered check gives its recorded verdict; the CLI and formats."""


import pytest
from dsclab.symbolic.checking import CheckResult, Verdict, run_check
from dsclab.symbolic.expected import EXPECTED_FILE, load_expected
from dsclab.verify.studies.checks import (
    CHECK_MODULES,
    CheckReport,
    Difference,
    ExpectedFileError,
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
def test_every_check_gives_its_recorded_result(cid):
    result = run_check(REG[cid])
    assert result.verdict == REG[cid].expect, result.evidence
    assert result.as_expected, "; ".join(map(str, result.differences))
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


def test_a_changed_expectation_flips_the_exit_code(tmp_path):
    path = tmp_path / "e.toml"
    path.write_text('[eq25]\nverdict = "refuted"\n', encoding="utf-8")
    report = run_checks(only=["eq25"], expected=path)
    assert not report.ok and [r.id for r in report.unexpected] == ["eq25"]
    (d,) = report.differences["eq25"]
    assert (d.field, d.expected, d.got) == ("verdict", "refuted", "holds")


def test_a_check_without_a_record_differs(tmp_path):
    path = tmp_path / "e.toml"
    path.write_text('[eq13]\nverdict = "holds"\n', encoding="utf-8")
    report = run_checks(only=["eq13", "eq25"], expected=path)
    assert [r.id for r in report.unexpected] == ["eq25"]
    assert report.differences["eq25"][0].field == "record"


def test_a_malformed_expected_file_raises_before_any_check_runs(tmp_path):
    path = tmp_path / "e.toml"
    path.write_text('[eq25]\nverdict = "holds"\ncounterexample = 1\n', encoding="utf-8")
    with pytest.raises(ExpectedFileError, match=r"\[eq25\]\.counterexample"):
        run_checks(only=["eq25"], expected=path)


def test_a_record_without_a_check_is_a_difference_of_the_report():
    r = CheckResult("eq13", "c", "m", Verdict.HOLDS, Verdict.HOLDS, "e", differences=())
    report = CheckReport((r,), 0.0, orphans=("eq99",))
    assert not report.ok and list(report.differences) == ["eq99"]
    assert "eq99" in report.to_table().splitlines()[-1]
    assert report.to_dict()["records_without_check"] == ["eq99"]


def test_the_table_prints_expected_vs_got_under_the_check():
    diff = Difference("condition", "S11 > -1/(k1*v_r)", "S11 > -2/(k1*v_r)", "why")
    r = CheckResult("eq14-h2", "c", "m", Verdict.HOLDS_IF, Verdict.HOLDS_IF, "e",
                    differences=(diff,))
    lines = CheckReport((r,), 0.0).to_table().splitlines()
    at = next(i for i, line in enumerate(lines) if "! condition differs (why)" in line)
    assert lines[at + 1].split() == ["expected:", "S11", ">", "-1/(k1*v_r)"]
    assert lines[at + 2].split() == ["got:", "S11", ">", "-2/(k1*v_r)"]
    assert "! differs from the record" in lines[2]
    assert lines[-1].endswith("1 differ from the records in expected.toml: eq14-h2")


def test_the_shipped_file_has_a_record_for_every_check_and_no_other():
    assert set(load_expected(EXPECTED_FILE)) == set(REG)
