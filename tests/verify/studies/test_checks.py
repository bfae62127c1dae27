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


# --------------------------------------------------------------------------------------
# the check cache (keyed by the symbolic source)
# --------------------------------------------------------------------------------------

import json  # noqa: E402
import warnings  # noqa: E402

from dsclab.design.compile import CacheWarning  # noqa: E402
from dsclab.verify.studies import check_cache, result_cache  # noqa: E402

_FEW = ["eq6", "eq11"]


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    """A fresh cache directory of this test only."""
    monkeypatch.setenv("DSCLAB_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def _cache_file(cache_dir):
    files = sorted((cache_dir / "results").glob("checks-*.json"))
    assert len(files) == 1, files
    return files[0]


def test_a_second_run_reads_the_cache_and_gives_the_same_report(cache_dir):
    first = run_checks(only=_FEW)
    second = run_checks(only=_FEW)
    assert first.from_cache == 0 and second.from_cache == 2
    assert [r.to_dict() for r in first.results] == [r.to_dict() for r in second.results]
    assert second.ok and "2 read from the check cache" in second.to_table()
    assert "read from the check cache" not in first.to_table()
    assert second.to_dict()["from_cache"] == 2


def test_no_cache_runs_every_check(cache_dir):
    run_checks(only=_FEW)
    assert run_checks(only=_FEW, cache=False).from_cache == 0


def test_editing_a_symbolic_source_invalidates_the_cache(cache_dir, tmp_path, monkeypatch):
    """The key hashes the files of the symbolic layer: an edited copy gives a new key."""
    import shutil
    root = tmp_path / "src"
    for pkg in result_cache.FINGERPRINT_PACKAGES:
        shutil.copytree(result_cache._ROOT / pkg, root / pkg,
                        ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(result_cache, "_ROOT", root)
    run_checks(only=_FEW)
    assert run_checks(only=_FEW).from_cache == 2
    with open(root / "symbolic" / "kinematics.py", "a", encoding="utf-8") as fh:
        fh.write("\n# an edit\n")
    assert run_checks(only=_FEW).from_cache == 0
    assert len(list((cache_dir / "results").glob("checks-*.json"))) == 2


def test_another_expected_file_is_another_key(cache_dir, tmp_path):
    other = tmp_path / "expected.toml"
    other.write_text(EXPECTED_FILE.read_text(encoding="utf-8") + "\n# reviewed again\n",
                     encoding="utf-8")
    run_checks(only=_FEW)
    assert run_checks(only=_FEW, expected=other).from_cache == 0


@pytest.mark.parametrize("damage", ["not json", "foreign key", "bad verdict", "other claim",
                                    "error verdict", "bad number"])
def test_a_damaged_cache_file_is_ignored_with_a_warning(cache_dir, damage):
    run_checks(only=_FEW)
    path = _cache_file(cache_dir)
    data = json.loads(path.read_text(encoding="utf-8"))
    rec = data["payload"]["results"]["eq6"]
    if damage == "not json":
        path.write_text("{", encoding="utf-8")
    else:
        if damage == "foreign key":
            data["key"] = "0" * 64
        elif damage == "bad verdict":
            rec["verdict"] = "surely"
        elif damage == "other claim":
            rec["claim"] = "1 = 2"
        elif damage == "error verdict":
            rec["verdict"] = "error"
        elif damage == "bad number":
            rec["seconds"] = "__import__('os')"
        path.write_text(json.dumps(data), encoding="utf-8")
    with pytest.warns(CacheWarning, match="ignoring the cached results"):
        again = run_checks(only=_FEW)
    assert again.from_cache == 0 and again.ok
    with warnings.catch_warnings():
        warnings.simplefilter("error")   # the rewritten file is trusted again, silently
        assert run_checks(only=_FEW).from_cache == 2


def test_a_failed_check_is_not_cached(cache_dir):
    res = CheckResult("x", "c", "m", Verdict.ERROR, Verdict.HOLDS, "boom", differences=())
    ok = CheckResult("y", "c", "m", Verdict.HOLDS, Verdict.HOLDS, "e", differences=())
    path = check_cache.store_results("k" * 64, {"x": res, "y": ok}, expected_file="e.toml")
    assert set(json.loads(path.read_text())["payload"]["results"]) == {"y"}


def test_cached_results_keep_the_latex_the_report_shows(cache_dir):
    from dsclab.verify.report.notebook import check_record
    fresh = run_checks(only=["eq14-h2"], cache=False).results[0]
    run_checks(only=["eq14-h2"])
    cached = run_checks(only=["eq14-h2"]).results[0]
    assert isinstance(cached, check_cache.CachedCheckResult)
    want, got = check_record(fresh), check_record(cached)
    want.pop("seconds"), got.pop("seconds")
    assert got == want and "condition_latex" in got
