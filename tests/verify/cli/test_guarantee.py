"""``dsclab guarantee``: the table, JSON, files and bad input."""

import json

import pytest
from dsclab.verify.cli import main


@pytest.mark.slow
def test_guarantee_table_and_files(tmp_path, capsys):
    assert main(["guarantee", "--scenario", "paper", "--starts", "1", "--out",
                 str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for word in ("zeta_max", "epsilon_min", "V(0)", "verdict: not covered",
                 "worst Vdot margin", "p1 ≥", "p2 ≥",
                 "Theorem 1 gives no useful bound for this scenario"):
        assert word in out, word
    for name in ("guarantee.txt", "guarantee.json", "guarantee.png"):
        assert (tmp_path / name).exists()
    d = json.loads((tmp_path / "guarantee.json").read_text())
    assert d["covered"] is False and d["run"]["worst"] is not None


@pytest.mark.slow
def test_guarantee_json(capsys):
    assert main(["guarantee", "--starts", "1", "--mu", "0.5", "--format", "json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["mu"] == 0.5 and d["mu_choice"] == "given" and d["verdict"] == "refuted"
    assert set(d) >= {"zeta_entries", "epsilon_min", "V0", "mu_star", "level", "run",
                      "conservatism", "ultimate", "verdict_line"}


@pytest.mark.parametrize("argv", [["--mu", "0"], ["--mu", "-1"], ["--mu", "inf"],
                                  ["--mu", "nan"], ["--starts", "0"]])
def test_bad_input_exits_2_with_one_line(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["guarantee", *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err and "guarantee" in err[-1] and len([x for x in err if "error" in x]) == 1
