"""Tests of dsclab fit (dsclab.verify.cli.fit): options, exit statuses, files.

The library is tested in tests/verify/studies/test_fit.py.
"""

import json

import pytest
from dsclab.design.scenario import Scenario
from dsclab.verify.cli import main

_ONE = ('[[hypothesis]]\nname = "euler-10ms"\nintegrator = "euler"\ndt = 0.01\n'
        'disturbance = false\n')


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("fit")
    scen = d / "short.toml"
    Scenario.load("paper").with_simulation(duration=3.0).to_toml(scen)
    hyp = d / "one.toml"
    hyp.write_text(_ONE)
    return str(scen), str(hyp)


def _run(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:          # argparse's one-line error for a malformed value
        code = exc.code
    return code, capsys.readouterr()


@pytest.mark.parametrize("argv, option", [
    (["--release", "k9"], "--release"),
    (["--release", "k1=0"], "--release k1"),
    (["--release", "k1=-20%"], "--release k1"),
    (["--release", "delta1"], "--release"),
    (["--hypotheses", "{bad}"], "valid TOML"),
    (["--hypotheses", "{missing}"], "hypotheses file"),
    (["--starts", "0"], "--starts"),
    (["--max-evaluations", "0"], "--max-evaluations"),
    (["--until", "0.5"], "until"),
])
def test_bad_input_is_one_line_and_exit_2(argv, option, capsys, tmp_path, files):
    scen, hyp = files
    bad = tmp_path / "bad.toml"
    bad.write_text("[[hypothesis]\nname = ")
    argv = [a.replace("{bad}", str(bad)).replace("{missing}", str(tmp_path / "no.toml"))
            for a in argv]
    code, out = _run(["fit", "--scenario", scen, "--hypotheses", hyp, "--progress", "off",
                      "--out", str(tmp_path / "o"), *argv], capsys)
    assert code == 2, out.err
    assert len(out.err.strip().splitlines()) == 1 and option in out.err, out.err
    assert "Traceback" not in out.err


def test_a_scenario_that_is_not_the_papers_task_is_refused(capsys, tmp_path, files):
    scen, hyp = files
    doc = Scenario.load(scen).to_dict()
    doc["initial"]["robot"] = [0.0, 0.0, 0.0]
    other = tmp_path / "other.toml"
    Scenario.from_dict(doc).to_toml(other)
    code, out = _run(["fit", "--scenario", str(other), "--hypotheses", hyp, "--progress", "off",
                      "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "scenario: expected the paper's reference" in out.err


def test_a_short_fit_writes_its_files_and_exit_0(capsys, tmp_path, files):
    scen, hyp = files
    code, out = _run(["fit", "--scenario", scen, "--hypotheses", hyp, "--screen", "4",
                      "--max-evaluations", "30", "--starts", "1", "--workers", "1",
                      "--progress", "off", "--out", str(tmp_path / "o")], capsys)
    doc = json.loads((tmp_path / "o" / "fit.json").read_text())
    assert code == (0 if doc["converged"] else 1), out.err
    for name in ("paper-fitted.toml", "fit.txt", "fit.json", "fit_fig2.png", "fit_fig3.png"):
        assert (tmp_path / "o" / name).is_file(), name
    assert "best hypothesis euler-10ms" in out.out
    assert doc["best_hypothesis"]["name"] == "euler-10ms"
    assert Scenario.load(tmp_path / "o" / "paper-fitted.toml").name == "paper-fitted"
    # a second run into the same folder needs --force
    code, out = _run(["fit", "--scenario", scen, "--hypotheses", hyp, "--progress", "off",
                      "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "--force" in out.err


def test_a_fit_that_does_not_converge_says_so_and_exit_1(capsys, tmp_path, files):
    scen, hyp = files
    code, out = _run(["fit", "--scenario", scen, "--hypotheses", hyp, "--screen", "1",
                      "--max-evaluations", "1", "--starts", "1", "--workers", "1",
                      "--progress", "off", "--out", str(tmp_path / "o")], capsys)
    assert code == 1
    assert "did NOT converge" in out.err and len(out.err.strip().splitlines()) == 1
    assert (tmp_path / "o" / "paper-fitted.toml").is_file()     # the best point, written


def test_a_fit_over_the_time_budget_is_refused_before_any_run(capsys, tmp_path, files):
    scen, hyp = files
    code, out = _run(["fit", "--scenario", scen, "--hypotheses", hyp, "--max-time", "1s",
                      "--max-evaluations", "5000", "--progress", "off",
                      "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "--max-time" in out.err and len(out.err.strip().splitlines()) == 1
