"""``dsclab codegen``: files, hashes, refusal to overwrite, float vs double, bad options."""

import pytest
from dsclab.verify.cli import main


@pytest.mark.parametrize("argv, needle", [
    (["codegen"], "--out"),
    (["codegen", "--out", "x", "--real", "half"], "--real"),
    (["codegen", "--out", "x", "--gains", "static"], "--gains"),
    (["codegen", "--out", "x", "--discretization", "continuous"], "--discretization"),
    (["codegen", "--out", "x", "--int", "int16"], "--int"),
    (["codegen", "--out", "x", "--int", "long"], "--int"),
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


def test_codegen_casadi_and_int32_write_the_saved_functions_and_readme(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["codegen", "--out", str(out), "--with-plant", "--casadi", "--int", "int32"]) == 0
    text = capsys.readouterr().out
    manifest = (out / "MANIFEST.sha256").read_text()
    for name in ("dsc_controller_step.casadi", "dsc_controller_init.casadi", "plant_rhs.casadi",
                 "README.md"):
        assert (out / name).exists() and f"  {name}\n" in manifest, name
        assert name in text, name
    assert "int32" in text and "in place" in text and "dsc_controller_init" in text
    assert "#define casadi_int int32_t" in (out / "dsc_controller.h").read_text()
    assert "dsc_controller_step.casadi" in (out / "README.md").read_text()


def test_codegen_help_documents_int_and_casadi(capsys):
    with pytest.raises(SystemExit):
        main(["codegen", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    for needle in ("--int {int64,int32}", "int32 = int32_t", "--casadi",
                   "casadi.Function.load without dsclab", "dsc_controller_init", "README.md"):
        assert needle in help_text, needle


def test_codegen_of_a_limited_scenario_says_what_is_compiled_in(tmp_path, capsys):
    from dsclab.design.limits import ActuatorLimits
    from dsclab.design.scenario import Scenario
    scen = tmp_path / "lim.toml"
    Scenario.paper().replace(actuator=ActuatorLimits(u_max=(12.0, 12.0), i_max=(3.0, 3.0),
                                                     freeze_adaptation=True)).to_toml(scen)
    assert main(["codegen", "--scenario", str(scen), "--out", str(tmp_path / "c")]) == 0
    out = capsys.readouterr().out
    assert "u clamped to ±(12, 12) V; ahat frozen while clamped" in out
    assert "current limit i_max = (3, 3) A: the drive's, not in the controller" in out
    words = (tmp_path / "c" / "dsc_controller.h").read_text().split()
    assert "u_max = (12.0, 12.0) V" in " ".join(w for w in words if w != "*")
    assert main(["codegen", "--out", str(tmp_path / "p")]) == 0
    assert "actuator limits" not in capsys.readouterr().out
