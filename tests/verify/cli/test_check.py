"""``dsclab check``: one-line errors, table and JSON, the exit status follows the verdicts."""

import json

import dsclab.symbolic.error_surfaces as es
from dsclab.verify.cli import main


def test_cli_unknown_id_is_one_line_exit_2(capsys):
    assert main(["check", "--only", "eq99"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "eq99" in err and "valid ids" in err and "eq36" in err


def test_cli_table_and_json(tmp_path, capsys):
    assert main(["check", "--only", "eq11", "remark4", "--progress", "off"]) == 0
    table = capsys.readouterr().out
    assert "eq11" in table and "refuted" in table and "counterexample" in table
    out = tmp_path / "c.json"
    assert main(["check", "--only", "eq13", "--format", "json", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["ok"] is True
    (entry,) = data["checks"]
    assert set(entry) >= {"id", "claim", "method", "verdict", "condition", "counterexample",
                          "evidence", "seconds"}
    assert entry["id"] == "eq13" and entry["verdict"] == "holds"
    capsys.readouterr()


def test_a_regression_in_the_symbolic_code_flips_the_exit_code(monkeypatch, capsys):
    """Break (11) in the library: check eq11 must refute it and `dsclab check` exit 1."""
    good = es.eq11_error_dynamics
    monkeypatch.setattr(es, "eq11_error_dynamics", lambda: good().subs(es.v_r, 2 * es.v_r))
    assert main(["check", "--only", "eq11", "eq13"]) == 1
    out = capsys.readouterr().out
    assert "! expected holds" in out
