"""The file system as an adversary: every unusable ``--out``, an existing report, a closed pipe,
an unusable compile cache.  Each ends in one line and a documented exit status, never a traceback.

Every command fails before its work starts (except ``sensitivity``, whose output is
claimed when it is saved), so the cases are cheap: tiny scenarios, a few runs.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from dsclab.design import outdir
from dsclab.design.errors import OutputError
from dsclab.design.scenario import Scenario
from dsclab.verify.cli import main


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("scenario") / "tiny.toml"
    Scenario.load("paper").with_simulation(duration=0.5).to_toml(path)
    return str(path)


#: command → its arguments besides --out (the cheapest that get to writing).
def _commands(tiny: str) -> dict[str, list[str]]:
    return {
        "simulate": ["simulate", "--scenario", tiny, "--noise", "off", "--progress", "off"],
        "paper": ["paper", "--scenario", tiny, "--progress", "off"],
        "report": ["report", "--scenario", tiny, "--progress", "off"],
        "sweep": ["sweep", "--scenario", tiny, "--vary", "k1=1,2", "--workers", "1",
                  "--progress", "off"],
        "codegen": ["codegen", "--scenario", tiny],
        "analyze": ["analyze", "--scenario", tiny],
        "complexity": ["complexity", "--no-timing"],
        "montecarlo": ["montecarlo", "--scenario", tiny, "--n", "2", "--t0", "0.1",
                       "--progress", "off"],
        "sensitivity": ["sensitivity", "--scenario", tiny, "--method", "local", "--t0", "0.1"],
        "guarantee": ["guarantee", "--scenario", tiny, "--starts", "1", "--progress", "off"],
        "tune": ["tune", "--scenario", tiny, "--t0", "0.1", "--vary", "k1", "--starts", "1",
                 "--max-iter", "1", "--seeds", "1", "--validation-seeds", "0",
                 "--progress", "off"],
        "fit": ["fit", "--scenario", tiny, "--starts", "1", "--screen", "1",
                "--max-evaluations", "1", "--progress", "off"],
        "sample-rate": ["sample-rate", "--scenario", tiny, "--after", "0.1",
                        "--max-sample-time", "0.002", "--progress", "off"],
        "antiwindup": ["antiwindup", "--scenario", tiny, "--u-max", "12", "--after", "0.1",
                       "--progress", "off"],
        "check": ["check", "--only", "eq36", "--progress", "off"],   # --out is a FILE
    }


_SLOW = {"sensitivity"}    # runs the study before it saves (the CLI claims --out late)
COMMANDS = [pytest.param(c, marks=pytest.mark.slow) if c in _SLOW else c
            for c in _commands("")]


def _one_line_exit_2(argv, capsys, *needles):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err and "internal error" not in err, err
    for needle in needles:
        assert needle in err, err
    return err


@pytest.mark.parametrize("command", COMMANDS)
def test_out_that_is_the_wrong_kind_of_thing(command, tiny, tmp_path, capsys):
    """A file where a directory is wanted (a directory where ``check`` wants a file)."""
    if command == "check":
        target, problem = tmp_path, "is a directory, not a file"
    else:
        target, problem = tmp_path / "a-file", "is a file, not a directory"
        target.write_text("keep me\n")
    err = _one_line_exit_2([*_commands(tiny)[command], "--out", str(target)], capsys,
                           str(target))
    if command == "sweep":   # the sweep's own words
        problem = "--out: expected a directory"
    assert problem in err
    if target.is_file():
        assert target.read_text() == "keep me\n"


@pytest.mark.parametrize("command", COMMANDS)
def test_out_under_a_file(command, tiny, tmp_path, capsys):
    """Cannot be created, even by root: a parent is a file."""
    (tmp_path / "a-file").write_text("")
    target = tmp_path / "a-file" / "sub"
    _one_line_exit_2([*_commands(tiny)[command], "--out", str(target)], capsys, str(target))


@pytest.fixture
def refuse_writes(monkeypatch):
    """Make one directory refuse new files, as a read-only mount does (root ignores mode bits)."""
    real = outdir.tempfile.mkstemp
    refused: list[Path] = []

    def mkstemp(*args, dir=None, **kw):
        if dir is not None and any(Path(dir) == p for p in refused):
            raise OSError(30, "Read-only file system")
        return real(*args, dir=dir, **kw)
    monkeypatch.setattr(outdir.tempfile, "mkstemp", mkstemp)
    return refused


@pytest.mark.parametrize("command", COMMANDS)
def test_out_that_cannot_be_written(command, tiny, tmp_path, capsys, refuse_writes):
    ro = tmp_path / "ro"
    ro.mkdir()
    refuse_writes.append(ro)
    target = ro / "x.txt" if command == "check" else ro
    _one_line_exit_2([*_commands(tiny)[command], "--out", str(target)], capsys,
                     str(ro), "read-only file system")
    assert os.listdir(ro) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a mode-0500 directory anyway")
@pytest.mark.parametrize("command", ["simulate", "codegen", "check", "sweep"])
def test_out_in_a_mode_read_only_directory(command, tiny, tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o500)
    target = ro / "x.txt" if command == "check" else ro / "sub"
    _one_line_exit_2([*_commands(tiny)[command], "--out", str(target)], capsys, str(target))


def test_prepare_output_dir_messages(tmp_path, refuse_writes):
    (tmp_path / "f").write_text("")
    cases = {tmp_path / "f": "is a file, not a directory",
             tmp_path / "f" / "a" / "b": "cannot be created: f is a file"}
    for path, problem in cases.items():
        with pytest.raises(OutputError) as info:
            outdir.prepare_output_dir(path)
        assert info.value.problem == problem and isinstance(info.value, OSError)
    refuse_writes.append(tmp_path / "d")
    with pytest.raises(OutputError, match="is not writable"):
        outdir.prepare_output_dir(tmp_path / "d")


# --------------------------------------------------------------------------------------
# dsclab report does not overwrite without --force; dsclab paper rewrites its own folder
# --------------------------------------------------------------------------------------

_TRIVIAL = '# %% tags=["parameters"]\nSCENARIO = "paper"\n\n# %%\nprint("a short report")\n'


def test_report_refuses_to_overwrite_without_force(tmp_path, monkeypatch, capsys):
    from dsclab.verify.report import build as reporting
    monkeypatch.setattr(reporting, "report_source", lambda: _TRIVIAL)
    html = tmp_path / "derivation.html"
    html.write_text("an earlier report")
    _one_line_exit_2(["report", "--out", str(tmp_path), "--progress", "off"], capsys,
                     "derivation.html", "--force")
    assert html.read_text() == "an earlier report"
    assert main(["report", "--out", str(tmp_path), "--progress", "off", "--format", "ipynb"]) == 0
    capsys.readouterr()   # only the notebook is written: the page is not in its way
    _one_line_exit_2(["report", "--out", str(tmp_path), "--progress", "off", "--format",
                      "ipynb"], capsys, "derivation.ipynb")
    assert main(["report", "--out", str(tmp_path), "--progress", "off", "--force"]) == 0
    assert html.read_text().startswith("<!DOCTYPE html>")


def test_paper_reruns_into_its_own_folder(tmp_path, monkeypatch, capsys):
    from dsclab.verify import paper
    from dsclab.verify.report import build as reporting
    monkeypatch.setattr(reporting, "report_source", lambda: _TRIVIAL)
    monkeypatch.setattr(paper, "PAPER_STEPS", [("report", paper.paper_report_step)])
    argv = ["paper", "--out", str(tmp_path), "--progress", "off"]
    assert main(argv) == 0 and main(argv) == 0, capsys.readouterr().err
    assert (tmp_path / "derivation.html").exists() and (tmp_path / "summary.txt").exists()


# --------------------------------------------------------------------------------------
# real processes: a closed pipe, an unusable cache directory
# --------------------------------------------------------------------------------------

def _dsclab(args, *, env=None, closed_stdout=False, timeout=300):
    """Run ``python -m dsclab.verify.cli ARGS``; with ``closed_stdout`` its stdout is a pipe
    nobody reads (closed before the child writes, as ``| head`` does once it has its line)."""
    cmd = [sys.executable, "-m", "dsclab.verify.cli", *args]
    if not closed_stdout:
        return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout,
                              check=False)
    r, w = os.pipe()
    os.close(r)
    try:
        return subprocess.run(cmd, stdout=w, stderr=subprocess.PIPE, text=True, env=env,
                              timeout=timeout, check=False)
    finally:
        os.close(w)


@pytest.mark.parametrize("args", [["check", "--only", "eq36", "--format", "json"],
                                  ["--version"]])
def test_a_closed_pipe_is_exit_141_and_silent(args):
    proc = _dsclab(args, closed_stdout=True)
    assert proc.returncode == 141, proc.stderr
    assert proc.stderr == ""     # no traceback, no "Exception ignored ... BrokenPipeError"


def test_help_into_a_closed_pipe_prints_no_traceback():
    proc = _dsclab(["--help"], closed_stdout=True)
    assert proc.returncode in (0, 141) and proc.stderr == "", proc.stderr  # argparse swallows it


@pytest.mark.slow  # a cold temporary cache: the simulation library is compiled (~20 s)
def test_an_unusable_cache_dir_is_one_warning_and_the_run_goes_on(tiny, tmp_path):
    (tmp_path / "f").write_text("")
    env = {**os.environ, "DSCLAB_CACHE_DIR": str(tmp_path / "f" / "cache")}
    proc = _dsclab(["simulate", "--scenario", tiny, "--noise", "off", "--out",
                    str(tmp_path / "run"), "--progress", "off"], env=env)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("dsclab: warning: "), proc.stderr
    assert "cannot be used" in lines[0] and "Traceback" not in proc.stderr
    assert (tmp_path / "run" / "trace.npz").exists()
