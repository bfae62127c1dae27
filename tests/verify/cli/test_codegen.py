"""``dsclab codegen``: files, hashes, refusal to overwrite, float vs double, bad options."""

import pytest
from dsclab.verify.cli import main


@pytest.mark.parametrize("argv, needle", [
    (["codegen"], "--out"),
    (["codegen", "--out", "x", "--real", "half"], "--real"),
    (["codegen", "--out", "x", "--gains", "static"], "--gains"),
    (["codegen", "--out", "x", "--discretization", "continuous"], "--discretization"),
    (["codegen", "--out", "x", "--scenario", "missing.toml"], "missing.toml"),
    (["simulate", "--discretization", "zoh"], "--discretization"),
    (["simulate", "--controller-lib", "no/such/libdsc.so"], "--controller-lib"),
    (["simulate", "--integrator", "cvodes", "--discretization", "euler"], "discretization"),
])
def test_bad_codegen_and_controller_options_are_one_line_exit_2(argv, needle, capsys):
    with pytest.raises(SystemExit) as info:
        raise SystemExit(main(argv))
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert needle in err


def test_codegen_writes_prints_hash_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["codegen", "--out", str(out), "--harness"]) == 0
    text = capsys.readouterr().out
    assert "sha256 of all files" in text and "floating-point operations per call" in text
    assert (out / "plant_rhs.c").exists()          # --harness implies --with-plant
    first = (out / "MANIFEST.sha256").read_text()
    assert main(["codegen", "--out", str(out), "--harness"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--force" in err and len(err.splitlines()) == 1
    assert main(["codegen", "--out", str(out), "--harness", "--force"]) == 0
    assert (out / "MANIFEST.sha256").read_text() == first
    f = tmp_path / "file"
    f.write_text("")
    assert main(["codegen", "--out", str(f)]) == 2


def test_codegen_float_reports_the_error_against_double(tmp_path, capsys):
    assert main(["codegen", "--out", str(tmp_path), "--real", "float",
                 "--scenario", "paper-noise-free"]) == 0
    text = capsys.readouterr().out
    assert "float vs double" in text and "max |float - double|" in text
