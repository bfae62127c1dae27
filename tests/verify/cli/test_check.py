"""``dsclab check``: one-line errors, table and JSON, the exit status follows the records."""

import json
import tomllib

import dsclab.symbolic.error_surfaces as es
from dsclab.symbolic.expected import Expected, expected_toml, load_expected
from dsclab.verify.cli import main


def test_cli_unknown_id_is_one_line_exit_2(capsys):
    assert main(["check", "--only", "eq99"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "eq99" in err and "valid ids" in err and "eq36" in err


def test_cli_only_eq11_matches_the_shipped_file(capsys):
    assert main(["check", "--only", "eq11", "--progress", "off"]) == 0
    assert "all as recorded" in capsys.readouterr().out


def test_cli_table_and_json(tmp_path, capsys):
    mine = tmp_path / "expected.toml"      # this run's results, so the test judges the format
    assert main(["check", "--only", "eq11", "remark4", "--write-expected", str(mine)]) == 0
    assert main(["check", "--only", "eq11", "remark4", "--progress", "off",
                 "--expected", str(mine)]) == 0
    table = capsys.readouterr().out
    assert "eq11" in table and "refuted" in table and "counterexample" in table
    out = tmp_path / "c.json"
    assert main(["check", "--only", "eq13", "--format", "json", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["ok"] is True and data["records_without_check"] == []
    (entry,) = data["checks"]
    assert set(entry) >= {"id", "claim", "method", "verdict", "condition", "counterexample",
                          "evidence", "seconds", "differences"}
    assert entry["id"] == "eq13" and entry["verdict"] == "holds" and entry["differences"] == []
    capsys.readouterr()


def test_a_regression_in_the_symbolic_code_flips_the_exit_code(monkeypatch, capsys):
    """Break (11) in the library: check eq11 must refute it and `dsclab check` exit 1."""
    good = es.eq11_error_dynamics
    monkeypatch.setattr(es, "eq11_error_dynamics", lambda: good().subs(es.v_r, 2 * es.v_r))
    assert main(["check", "--only", "eq11", "eq13", "--no-cache"]) == 1
    out = capsys.readouterr().out
    assert "! expected holds" in out and "expected: holds" in out and "got:      refuted" in out


def test_a_malformed_expected_file_is_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[eq11]\nverdict = 'holds'\ncondition = 'x >'\n", encoding="utf-8")
    assert main(["check", "--only", "eq11", "--expected", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("dsclab check: error: ")
    assert str(bad) in err and "[eq11].condition" in err
    assert main(["check", "--only", "eq11", "--expected", str(tmp_path / "none.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err


def _rewrite(path, cid, **changes):
    """The expected file at ``path`` with record ``cid`` changed."""
    records = load_expected(path)
    rec = records[cid]
    fields = {k: getattr(rec, k) for k in ("id", "verdict", "condition", "corrected",
                                            "counterexample", "condition_text",
                                            "corrected_text")}
    records[cid] = Expected(**{**fields, **changes})
    path.write_text(expected_toml(records.values()), encoding="utf-8")


def test_write_expected_round_trips_and_a_changed_record_exits_1(tmp_path, capsys):
    ids = ["eq11", "eq14-h2"]
    path = tmp_path / "expected.toml"
    assert main(["check", "--only", *ids, "--write-expected", str(path)]) == 0
    assert "wrote the expected results of 2 checks" in capsys.readouterr().out
    assert set(tomllib.loads(path.read_text(encoding="utf-8"))) == set(ids)
    assert main(["check", "--only", *ids, "--expected", str(path)]) == 0
    capsys.readouterr()

    # a changed condition, same verdict: exit 1, expected vs got printed
    changed = tmp_path / "changed.toml"
    changed.write_text(path.read_text(encoding="utf-8"), encoding="utf-8")
    _rewrite(changed, "eq14-h2", condition="S11 > -2/(k1*v_r)")
    assert main(["check", "--only", *ids, "--expected", str(changed)]) == 1
    out = capsys.readouterr().out
    assert "! condition differs" in out and "expected: S11 > -2/(k1*v_r)" in out
    assert "differ from the records" in out and "eq14-h2" in out.splitlines()[-1]

    # a changed counterexample, same verdict: exit 1
    moved = tmp_path / "moved.toml"
    moved.write_text(path.read_text(encoding="utf-8"), encoding="utf-8")
    cex = dict(load_expected(moved)["eq14-h2"].counterexample)
    cex["S11"] = cex["S11"] - 0.5
    _rewrite(moved, "eq14-h2", counterexample=cex)
    assert main(["check", "--only", "eq14-h2", "--expected", str(moved), "--format",
                 "json"]) == 1
    (entry,) = json.loads(capsys.readouterr().out)["checks"]
    assert [d["field"] for d in entry["differences"]] == ["counterexample"]


def test_a_changed_condition_in_the_code_under_the_same_verdict_exits_1(tmp_path, monkeypatch,
                                                                       capsys):
    """The issue's test: the verdict stays 'holds if', only the derived condition and
    counterexample move (h2's denominator with 2 k1 for k1), and `dsclab check` exits 1."""
    import dsclab.symbolic.virtual_control as vc
    path = tmp_path / "expected.toml"
    assert main(["check", "--only", "eq14-h2", "--write-expected", str(path)]) == 0
    good = vc.eq13_heading_gain
    monkeypatch.setattr(vc, "eq13_heading_gain", lambda: good().subs(vc.k1, 2 * vc.k1))
    capsys.readouterr()
    assert main(["check", "--only", "eq14-h2", "--expected", str(path), "--format",
                 "json", "--no-cache"]) == 1
    (entry,) = json.loads(capsys.readouterr().out)["checks"]
    assert entry["verdict"] == entry["expected"] == "holds if"
    fields = {d["field"] for d in entry["differences"]}
    assert fields and fields <= {"condition", "counterexample"}


def test_write_expected_reads_no_expected_file(tmp_path, capsys):
    """Regenerating must work even when the file to be replaced is broken."""
    bad = tmp_path / "bad.toml"
    bad.write_text("not toml = =\n", encoding="utf-8")
    out = tmp_path / "new.toml"
    assert main(["check", "--only", "eq13", "--expected", str(bad),
                 "--write-expected", str(out)]) == 0
    assert tomllib.loads(out.read_text(encoding="utf-8")) == {"eq13": {"verdict": "holds"}}
    capsys.readouterr()


def test_scenario_adds_theorem1_for_that_scenario(capsys):
    """``--scenario paper``: the table, then Theorem 1 with the paper's numbers; exit 0."""
    assert main(["check", "--only", "eq38-p1p2", "--scenario", "paper", "--progress", "off"]) == 0
    out = capsys.readouterr().out
    assert "Theorem 1 for scenario 'paper'" in out and "not covered (refuted)" in out
    assert "1.22221e+12" in out and "1.48148" in out      # V(0) and mu* of the paper scenario


def test_scenario_json_and_bad_scenario(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert main(["check", "--only", "eq38-p1p2", "--scenario", "paper", "--format", "json",
                 "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["theorem1"]["verdict"] == "refuted" and data["checks"][0]["id"] == "eq38-p1p2"
    capsys.readouterr()
    assert main(["check", "--scenario", str(tmp_path / "missing.toml")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "missing.toml" in err
    assert main(["check", "--scenario", "paper", "--write-expected",
                 str(tmp_path / "e.toml")]) == 2
    assert "--scenario" in capsys.readouterr().err


def test_a_changed_counterexample_in_the_code_under_the_same_verdict_exits_1(monkeypatch,
                                                                            capsys):
    """Only remark4's counterexample moves (its operating point v_r = 0.4 instead of 0.5):
    the verdict stays 'refuted', the shipped record differs, `dsclab check` exits 1."""
    import dsclab.symbolic.virtual_control as vc
    point = dict(vc.SECTION4_POINT)
    point[vc.v_r] = vc.sp.Rational(2, 5)
    monkeypatch.setattr(vc, "SECTION4_POINT", point)
    assert main(["check", "--only", "remark4", "--format", "json", "--no-cache"]) == 1
    (entry,) = json.loads(capsys.readouterr().out)["checks"]
    assert entry["verdict"] == entry["expected"] == "refuted"
    assert {d["field"] for d in entry["differences"]} == {"counterexample"}


def test_no_cache_reruns_a_check_the_cache_would_answer(tmp_path, monkeypatch, capsys):
    """A function changed in memory is invisible to the cache key: --no-cache sees it."""
    monkeypatch.setenv("DSCLAB_CACHE_DIR", str(tmp_path / "cache"))
    assert main(["check", "--only", "eq11", "--progress", "off"]) == 0
    good = es.eq11_error_dynamics
    monkeypatch.setattr(es, "eq11_error_dynamics", lambda: good().subs(es.v_r, 2 * es.v_r))
    assert main(["check", "--only", "eq11", "--progress", "off"]) == 0   # from the cache
    assert "1 read from the check cache" in capsys.readouterr().out
    assert main(["check", "--only", "eq11", "--progress", "off", "--no-cache"]) == 1
    assert "read from the check cache" not in capsys.readouterr().out
