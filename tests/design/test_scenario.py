"""Tests of :mod:`dsclab.design.scenario`: the paper scenario, validation, round trip, disturbance."""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from importlib.resources import files

import numpy as np
import pytest

from dsclab.design.errors import ScenarioError
from dsclab.design.scenario import ControllerOptions, Disturbance, Scenario

PAPER_TOML = (files("dsclab.design") / "scenarios" / "paper.toml").read_text(encoding="utf-8")


# --- the paper's Section IV ------------------------------------------------------------

SECTION_IV = {
    "physical.R": 0.75, "physical.d": 0.3, "physical.r": 0.15, "physical.m_c": 30.0,
    "physical.m_w": 1.0, "physical.I_c": 15.625, "physical.I_w": 0.005, "physical.I_m": 0.0025,
    "physical.d11": 5.0, "physical.d22": 5.0,
    "physical.ra1": 2.5, "physical.ra2": 2.5, "physical.la1": 0.048, "physical.la2": 0.048,
    "physical.ke1": 0.02, "physical.ke2": 0.02, "physical.kt1": 0.2613, "physical.kt2": 0.2613,
    "physical.n1": 62.55, "physical.n2": 62.55,
    "gains.k1": 3.0, "gains.k2": 3.0, "gains.k3": 2.0, "gains.k4": 2.0, "gains.k5": 2.0,
    "gains.gamma1": 5.0, "gains.gamma2": 5.0, "gains.gamma3": 1e-5, "gains.gamma4": 1e-10,
    "gains.sigma1": 0.001, "gains.sigma2": 0.001, "gains.sigma3": 0.001, "gains.sigma4": 0.001,
    "gains.tau2": 0.01, "gains.tau3": 0.01,
    "initial.robot": (1.5, 1.5, math.pi / 2), "initial.reference": (2.0, 2.0, 0.0),
    "initial.ahat": (0.0, 0.0, 0.0, 0.0),
    "disturbance.kind": "gaussian", "disturbance.variance": 0.5,
    "simulation.duration": 60.0,
}


def _get(obj, dotted: str):
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


@pytest.mark.parametrize(("field", "value"), SECTION_IV.items(), ids=list(SECTION_IV))
def test_paper_scenario_has_section_iv_values(field, value):
    # A decimal literal parsed from TOML is the same double as the same Python literal,
    # so exact equality is the right check.
    assert _get(Scenario.paper(), field) == value


def test_paper_scenario_reference_segments():
    segments = Scenario.paper().reference.segments
    assert [(s.t_start, s.t_end) for s in segments] == [
        (0.0, 5.0), (5.0, 10.0), (10.0, 15.0), (15.0, 30.0), (30.0, 45.0), (45.0, 50.0),
        (50.0, 60.0)]
    assert [s.omega_gain for s in segments] == [0.0, 0.0, 0.0, 0.2, -0.2, 0.0, 0.0]


@pytest.mark.parametrize("name", ["paper", "paper-noise-free", "paper-fitted", "figure8",
                                  "waypoints"])
def test_toml_round_trip_gives_equal_scenario(name, tmp_path):
    scenario = Scenario.load(name)
    assert Scenario.from_dict(tomllib.loads(scenario.to_toml())) == scenario
    path = tmp_path / "round-trip.toml"
    scenario.to_toml(path)
    assert Scenario.load(path) == scenario


def test_paper_noise_free_only_switches_off_the_disturbance():
    paper, quiet = Scenario.load("paper"), Scenario.load("paper-noise-free")
    assert quiet.disturbance.kind == "none"
    assert quiet.name == "paper-noise-free"
    for f in dataclasses.fields(Scenario):
        if f.name not in ("name", "disturbance"):
            assert getattr(quiet, f.name) == getattr(paper, f.name), f.name
    np.testing.assert_array_equal(quiet.disturbance.sample(np.arange(10) * 1e-3),
                                  np.zeros((2, 10)))


# --- invalid scenario files ------------------------------------------------------------

def _sub(pattern: str, repl: str):
    """A mutation of the TOML text that must match exactly once (guards the test itself)."""
    def mutate(text: str) -> str:
        out, n = re.subn(pattern, repl, text, flags=re.MULTILINE)
        assert n == 1, f"mutation {pattern!r} matched {n} times"
        return out
    return mutate


def _append(extra: str):
    return lambda text: text + extra


BAD = [
    ("missing-k3", _sub(r"^k3 = 2\.0\n", ""), "gains.k3"),
    ("missing-physical", _sub(r"^\[physical\]\n(?:.+\n)+?\n", ""), "physical"),
    ("unknown-gain", _sub(r"^\[gains\]\n", "[gains]\nk9 = 1\n"), "gains.k9"),
    ("unknown-table", _append("\n[extras]\nfoo = 1\n"), "extras"),
    ("unknown-segment-key", _sub(r"^omega_gain = 0\.2\n", "omega_gain = 0.2\nomega_gian = 1\n"),
     "reference.segments[3].omega_gian"),
    ("k1-string", _sub(r"^k1 = 3\.0$", 'k1 = "three"'), "gains.k1"),
    ("k1-bool", _sub(r"^k1 = 3\.0$", "k1 = true"), "gains.k1"),
    ("robot-two-numbers", _sub(r"^robot = .*$", "robot = [1, 2]"), "initial.robot"),
    ("robot-string-element", _sub(r"^robot = .*$", 'robot = [1.5, "x", 0.0]'), "initial.robot[1]"),
    ("name-not-string", _sub(r'^name = "paper"$', "name = 3"), "name"),
    ("tau2-zero", _sub(r"^tau2 = 0\.01$", "tau2 = 0"), "gains.tau2"),
    ("tau2-negative", _sub(r"^tau2 = 0\.01$", "tau2 = -0.01"), "gains.tau2"),
    ("la1-zero", _sub(r"^la1 = 0\.048$", "la1 = 0"), "physical.la1"),
    ("k2-nan", _sub(r"^k2 = 3\.0$", "k2 = nan"), "gains.k2"),
    ("k2-inf", _sub(r"^k2 = 3\.0$", "k2 = inf"), "gains.k2"),
    ("kt1-minus-inf", _sub(r"^kt1 = 0\.2613$", "kt1 = -inf"), "physical.kt1"),
    ("integrator", _sub(r'^integrator = "auto"$', 'integrator = "rk5"'), "simulation.integrator"),
    ("euler-sampled", _sub(r'^integrator = "auto"$',
                           'integrator = "euler"\ndiscretization = "euler"'),
     "simulation.discretization"),
    ("x2f-one-number", _sub(r"^ahat = .*$", "ahat = [0.0, 0.0, 0.0, 0.0]\nx2f = [1.0]"),
     "initial.x2f"),
    ("x2f-three-numbers", _sub(r"^ahat = .*$", "ahat = [0.0, 0.0, 0.0, 0.0]\nx2f = [1, 2, 3]"),
     "initial.x2f"),
    ("x2f-scalar", _sub(r"^ahat = .*$", "ahat = [0.0, 0.0, 0.0, 0.0]\nx2f = 1.0"),
     "initial.x2f"),
    ("x3f-nan", _sub(r"^ahat = .*$", "ahat = [0.0, 0.0, 0.0, 0.0]\nx3f = [nan, 0.0]"),
     "initial.x3f[0]"),
    ("x3f-bool", _sub(r"^ahat = .*$", "ahat = [0.0, 0.0, 0.0, 0.0]\nx3f = [0.0, true]"),
     "initial.x3f[1]"),
    ("x3f-string", _sub(r"^ahat = .*$", 'ahat = [0.0, 0.0, 0.0, 0.0]\nx3f = "zero"'),
     "initial.x3f"),
    ("x2f-with-backstepping", _sub(r"^ahat = .*$", "ahat = [0.0, 0.0, 0.0, 0.0]\nx2f = [0, 0]"
                                   "\n[controller]\nkind = \"backstepping\""), "initial.x2f"),
    ("x3f-with-backstepping", _sub(r"^ahat = .*$", "ahat = [0.0, 0.0, 0.0, 0.0]\nx3f = [0, 0]"
                                   "\n[controller]\nkind = \"backstepping\""), "initial.x3f"),
    ("offset-above-1", _sub(r"^\[physical\]$", "figure_time_offset = 1.5\n[physical]"),
     "figure_time_offset"),
    ("offset-below-minus-1", _sub(r"^\[physical\]$", "figure_time_offset = -1.01\n[physical]"),
     "figure_time_offset"),
    ("offset-nan", _sub(r"^\[physical\]$", "figure_time_offset = nan\n[physical]"),
     "figure_time_offset"),
    ("offset-inf", _sub(r"^\[physical\]$", "figure_time_offset = inf\n[physical]"),
     "figure_time_offset"),
    ("offset-string", _sub(r"^\[physical\]$", 'figure_time_offset = "0.1 s"\n[physical]'),
     "figure_time_offset"),
    ("offset-bool", _sub(r"^\[physical\]$", "figure_time_offset = true\n[physical]"),
     "figure_time_offset"),
    ("integrator-dopri", _sub(r'^integrator = "auto"$', 'integrator = "dopri5"'),
     "simulation.integrator"),
    ("rtol-zero", _sub(r"^rtol = 1e-9$", "rtol = 0"), "simulation.rtol"),
    ("rtol-negative", _sub(r"^rtol = 1e-9$", "rtol = -1e-8"), "simulation.rtol"),
    ("rtol-nan", _sub(r"^rtol = 1e-9$", "rtol = nan"), "simulation.rtol"),
    ("rtol-inf", _sub(r"^rtol = 1e-9$", "rtol = inf"), "simulation.rtol"),
    ("rtol-one", _sub(r"^rtol = 1e-9$", "rtol = 1.0"), "simulation.rtol"),
    ("atol-zero", _sub(r"^atol = 1e-11$", "atol = 0"), "simulation.atol"),
    ("atol-negative", _sub(r"^atol = 1e-11$", "atol = -1e-12"), "simulation.atol"),
    ("atol-nan", _sub(r"^atol = 1e-11$", "atol = nan"), "simulation.atol"),
    ("atol-inf", _sub(r"^atol = 1e-11$", "atol = -inf"), "simulation.atol"),
    ("adaptive-sampled", _sub(r'^integrator = "auto"$',
                              'integrator = "adaptive"\ndiscretization = "euler"'),
     "simulation.discretization"),
    ("dt-zero", _sub(r"^dt = 0\.001$", "dt = 0"), "simulation.dt"),
    ("disturbance-kind", _sub(r'^kind = "gaussian"$', 'kind = "uniform"'), "disturbance.kind"),
    ("variance-negative", _sub(r"^variance = 0\.5$", "variance = -0.5"), "disturbance.variance"),
    ("seed-negative", _sub(r"^seed = 0$", "seed = -1"), "disturbance.seed"),
    ("t_end-before-t_start", _sub(r"^t_end = 5\.0$", "t_end = 0.0"), "reference.segments[0].t_end"),
    ("t_end-equal-t_start", _sub(r"^t_end = 10\.0$", "t_end = 5.0"), "reference.segments[1].t_end"),
    ("non-contiguous", _sub(r"^t_start = 5\.0$", "t_start = 6.0"), "reference.segments[1].t_start"),
    ("not-starting-at-0", _sub(r"^t_start = 0\.0$", "t_start = 1.0"),
     "reference.segments[0].t_start"),
    ("invalid-toml", _sub(r"^k1 = 3\.0$", "k1 = = 3.0"), "bad.toml"),
]


@pytest.mark.parametrize(("mutate", "field"), [(m, f) for _, m, f in BAD],
                         ids=[name for name, _, _ in BAD])
def test_bad_scenario_file_is_refused(tmp_path, mutate, field):
    path = tmp_path / "bad.toml"
    path.write_text(mutate(PAPER_TOML), encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        Scenario.load(path)
    err = info.value
    assert isinstance(err, ValueError)
    message = str(err)
    assert "\n" not in message and "\r" not in message, message
    assert message.startswith(f"{field}:") or field in message, message
    if field != "bad.toml":
        assert err.field == field


def test_unmodified_paper_file_loads(tmp_path):
    """The mutations above start from a file that is itself valid."""
    path = tmp_path / "bad.toml"
    path.write_text(PAPER_TOML, encoding="utf-8")
    assert Scenario.load(path) == Scenario.paper()


# --- disturbance -----------------------------------------------------------------------

def test_disturbance_same_seed_same_sequence():
    t = np.arange(2000) * 1e-3
    first, again = Disturbance(seed=7).sample(t), Disturbance(seed=7).sample(t)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, Disturbance(seed=8).sample(t))


def test_disturbance_is_held_over_each_interval():
    t = np.arange(1000) * 1e-3
    tau = Disturbance(seed=3, hold=0.01).sample(t)           # 10 samples per hold interval
    blocks = tau.reshape(2, 100, 10)
    np.testing.assert_array_equal(blocks, np.repeat(blocks[:, :, :1], 10, axis=2))
    assert np.all(np.diff(blocks[:, :, 0], axis=1) != 0)     # a new draw in every interval


def test_disturbance_does_not_depend_on_the_step():
    d = Disturbance(seed=0)                                   # hold = 1 ms
    fine = d.sample(np.arange(240_001) * 0.25e-3)             # 60 s at dt = 0.25 ms
    coarse = d.sample(np.arange(60_001) * 1e-3)               # 60 s at dt = 1 ms
    np.testing.assert_array_equal(fine[:, ::4], coarse)


def test_disturbance_statistics():
    n = 100_000
    tau = Disturbance(seed=0, variance=0.5).sample(np.arange(n) * 1e-3)
    # n independent N(0, 0.5) draws per wheel: the standard error of the sample variance is
    # 0.5·√(2/n) ≈ 2.2e-3 and of the mean √(0.5/n) ≈ 2.2e-3; 0.012 is ~5 standard errors.
    np.testing.assert_allclose(tau.var(axis=1), [0.5, 0.5], rtol=0, atol=0.012)
    np.testing.assert_allclose(tau.mean(axis=1), [0.0, 0.0], rtol=0, atol=0.012)
    # Independent wheels: |correlation| below ~5/√n.
    assert abs(np.corrcoef(tau)[0, 1]) < 5 / math.sqrt(n)


@pytest.mark.parametrize("disturbance", [Disturbance(kind="none"), Disturbance(variance=0.0)],
                         ids=["kind-none", "variance-0"])
def test_disturbance_off_is_zero(disturbance):
    np.testing.assert_array_equal(disturbance.sample(np.arange(5) * 1e-3), np.zeros((2, 5)))


def test_save_round_trips_and_refuses_to_overwrite(tmp_path):
    s = Scenario.paper().with_simulation(duration=7.0)
    path = s.save(tmp_path / "sub" / "mine.toml")
    assert path == tmp_path / "sub" / "mine.toml" and Scenario.load(path) == s
    with pytest.raises(FileExistsError, match="force=True"):
        Scenario.paper().save(path)
    assert Scenario.load(path) == s                   # untouched by the refused save
    Scenario.paper().save(path, force=True)
    assert Scenario.load(path) == Scenario.paper()
    with pytest.raises(IsADirectoryError):
        s.save(tmp_path, force=True)


# --- reading input: every fault of a file is one ScenarioError naming the file ---------

def _edited(tmp_path, old: str, new: str, name="s.toml"):
    assert old in PAPER_TOML
    f = tmp_path / name
    f.write_text(PAPER_TOML.replace(old, new, 1), encoding="utf-8")
    return f


def _nested(kind: str, depth: int) -> str:
    return ("[" * depth + "]" * depth) if kind == "array" else ("{a = " * depth + "1" + "}" * depth)


@pytest.mark.parametrize("content, needle", [
    (b"name = \"caf\xe9\"\n", "UTF-8"),
    (b"\xff\xfe n\x00a\x00m\x00e\x00", "NUL byte"),
    (PAPER_TOML.encode() + b"\x00", "NUL byte"),
    (b"# " + b"x" * (2**20) + b"\n", "at most 1048576 bytes"),
    (("x = " + _nested("array", 5000)).encode(), "nested"),
    (("x = " + _nested("table", 5000)).encode(), "nested"),
    (("x = " + _nested("array", 40)).encode(), "nested at most 16"),
    (b"x = " + b"9" * 5000, "valid TOML"),
    (b"name = [", "valid TOML"),
])
def test_bad_files_are_one_line_naming_the_file(tmp_path, content, needle):
    f = tmp_path / "bad.toml"
    f.write_bytes(content)
    with pytest.raises(ScenarioError) as info:
        Scenario.load(f)
    msg = str(info.value)
    assert msg.startswith(str(f)) and needle in msg and len(msg.splitlines()) == 1, msg


def test_file_size_cap_is_read_with_a_limit(tmp_path, monkeypatch):
    """Above the cap nothing past MAX_FILE_BYTES + 1 bytes is read (an endless stream)."""
    import dsclab.design.toml_input as mod
    monkeypatch.setattr(mod, "MAX_FILE_BYTES", 100)
    f = tmp_path / "big.toml"
    f.write_bytes(b"# " + b"x" * 200)
    with pytest.raises(ScenarioError, match="at most 100 bytes"):
        mod.read_toml(f, what="a file")


@pytest.mark.skipif(not __import__("os").path.exists("/dev/zero"), reason="no /dev/zero")
def test_endless_device_is_refused_at_once():
    with pytest.raises(ScenarioError, match="at most 1048576 bytes .*endless"):
        Scenario.load("/dev/zero")


def test_fifo_without_writer_does_not_hang(tmp_path):
    os = pytest.importorskip("os")
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs here")
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    with pytest.raises(ScenarioError, match="missing"):   # empty: no name, no tables
        Scenario.load(fifo)


def test_directory_is_one_line(tmp_path):
    with pytest.raises(ScenarioError, match="is a directory"):
        Scenario.load(tmp_path)


@pytest.mark.parametrize("old, new, field", [
    ("k1 = 3.0", "k1 = " + "1" + "0" * 400, "gains.k1"),
    ("seed = 0", "seed = 18446744073709551616", "disturbance.seed"),
    ("seed = 0", "seed = -1", "disturbance.seed"),
    ("seed = 0", "seed = 1.5", "disturbance.seed"),
    ("[simulation]", "[controller]\nnu = 0.5\n[simulation]", "controller.nu"),
    ("[simulation]", "[controller]\nnu = \"x\"\n[simulation]", "controller.nu"),
    ("[simulation]", "[controller]\nahat_max = {a = 1}\n[simulation]", "controller.ahat_max"),
    ("[simulation]", "[controller]\nkind = [1]\n[simulation]", "controller.kind"),
    ("duration = 60.0\ndt = 0.001", "duration = 1e300\ndt = 1e-300", "simulation.dt"),
    ("duration = 60.0", "duration = true", "simulation.duration"),
])
def test_bad_fields_are_one_line_naming_the_field(tmp_path, old, new, field):
    with pytest.raises(ScenarioError) as info:
        Scenario.load(_edited(tmp_path, old, new))
    assert str(info.value).startswith(field + ":"), str(info.value)


def test_disturbance_validates_on_replace():
    with pytest.raises(ScenarioError, match="disturbance.seed"):
        Scenario.paper().with_noise(True, seed=2**64)
    assert Scenario.paper().with_noise(True, seed=np.int64(3)).disturbance.seed == 3


def test_segment_count_is_capped():
    from dsclab.design.schedule import MAX_SEGMENTS, Schedule
    segs = [{"t_start": float(i), "t_end": float(i + 1)} for i in range(MAX_SEGMENTS + 1)]
    with pytest.raises(ScenarioError, match="reference.segments: expected at most"):
        Schedule.from_list(segs)
    assert len(Schedule.from_list(segs[:MAX_SEGMENTS]).segments) == MAX_SEGMENTS


@pytest.mark.parametrize("integrator", ["auto", "rk4", "euler", "adaptive", "cvodes"])
def test_every_integrator_name_loads(tmp_path, integrator):
    s = Scenario.load(_edited(tmp_path, 'integrator = "auto"', f'integrator = "{integrator}"'))
    assert s.simulation.integrator == integrator


def test_paper_integrator_is_auto_and_resolves_by_noise():
    from dsclab.design.scenario import BATCH_INTEGRATORS
    opts = Scenario.paper().simulation
    assert opts.integrator == "auto" and opts.integrator in BATCH_INTEGRATORS
    assert opts.resolved(noise=True) == "rk4" and opts.resolved(noise=False) == "adaptive"
    assert "adaptive" not in BATCH_INTEGRATORS and "cvodes" not in BATCH_INTEGRATORS
    # a sampled-data controller runs under "auto" (it resolves to rk4), not under "adaptive"
    euler = opts.__class__(integrator="auto", discretization="euler")
    assert euler.resolved(noise=False) == "rk4"
    with pytest.raises(ScenarioError, match=r"^simulation\.discretization:"):
        opts.__class__(integrator="adaptive", discretization="euler")

    assert "euler" not in BATCH_INTEGRATORS
    with pytest.raises(ScenarioError, match=r'^simulation\.discretization:.*"euler"'):
        opts.__class__(integrator="euler", discretization="rk4")


def test_every_integrator_of_the_tuple_loads_and_unknown_ones_do_not():
    from dsclab.design.scenario import INTEGRATORS, SimulationOptions
    assert INTEGRATORS == ("auto", "rk4", "euler", "adaptive", "cvodes")
    for name in INTEGRATORS:
        assert SimulationOptions(integrator=name).integrator == name
    assert SimulationOptions(integrator="euler").resolved(noise=True) == "euler"
    with pytest.raises(ScenarioError, match=r"^simulation\.integrator:"):
        SimulationOptions(integrator="Euler")


# --- the filter initial states and the figure time offset -------------------------------

def test_the_shipped_files_document_the_new_fields_without_setting_them():
    """paper.toml only comments on x2f, x3f, figure_time_offset: its values stay the paper's."""
    assert re.search(r"^# x2f = \[", PAPER_TOML, re.MULTILINE)
    assert re.search(r"^# x3f = \[", PAPER_TOML, re.MULTILINE)
    assert re.search(r"^# figure_time_offset = ", PAPER_TOML, re.MULTILINE)
    doc = tomllib.loads(PAPER_TOML)
    assert "x2f" not in doc["initial"] and "figure_time_offset" not in doc
    paper = Scenario.paper()
    assert paper.initial.x2f is None and paper.initial.x3f is None
    assert paper.figure_time_offset == 0.0
    assert "figure_time_offset" not in paper.to_dict() and "x2f" not in paper.to_dict()["initial"]


def test_filter_states_and_offset_round_trip(tmp_path):
    paper = Scenario.paper()
    s = paper.replace(initial=dataclasses.replace(paper.initial, x2f=(0.5, -0.25)),
                      figure_time_offset=-0.125)
    doc = s.to_dict()
    assert doc["initial"]["x2f"] == [0.5, -0.25] and "x3f" not in doc["initial"]
    assert doc["figure_time_offset"] == -0.125
    assert Scenario.load(s.save(tmp_path / "fitted.toml")) == s
    assert s != paper
    s3 = paper.replace(initial=dataclasses.replace(paper.initial, x3f=(0.0, 1)))
    assert s3.initial.x3f == (0.0, 1.0)
    assert Scenario.from_dict(tomllib.loads(s3.to_toml())) == s3


@pytest.mark.parametrize("offset", [-1.0, 1, 0.0, 1e-3])
def test_figure_time_offset_bounds_are_inclusive(offset):
    assert Scenario.paper().replace(figure_time_offset=offset).figure_time_offset == offset


def test_filter_states_are_refused_for_backstepping_when_set_together():
    paper = Scenario.paper()
    bs = ControllerOptions(kind="backstepping")
    with_x2f = dataclasses.replace(paper.initial, x2f=(0.0, 0.0))
    with pytest.raises(ScenarioError) as info:
        paper.replace(controller=bs, initial=with_x2f)
    msg = str(info.value)
    assert msg.startswith("initial.x2f:") and "backstepping" in msg and "no filters" in msg
    assert "\n" not in msg
    with pytest.raises(ScenarioError, match=r"^initial\.x3f:"):
        paper.with_controller(kind="backstepping").replace(
            initial=dataclasses.replace(paper.initial, x3f=(0.0, 0.0)))
    # without them backstepping loads as before
    assert paper.with_controller(kind="backstepping").controller.kind == "backstepping"


def test_switching_to_backstepping_drops_the_filter_states_and_nothing_else():
    """The baseline of a fitted scenario (dsclab paper, --controller backstepping)."""
    paper = Scenario.paper()
    fitted = paper.replace(initial=dataclasses.replace(
        paper.initial, x2f=(0.1, 0.2), x3f=(0.3, 0.4), current=(1.0, -1.0)),
        figure_time_offset=0.05)
    bs = fitted.with_controller(kind="backstepping")
    assert bs.initial.x2f is None and bs.initial.x3f is None
    assert bs.initial.current == (1.0, -1.0) and bs.figure_time_offset == 0.05
    assert bs.with_controller(kind="dsc").initial.x2f is None      # dropped, not hidden
    # other controller changes keep them
    assert fitted.with_controller(adaptation="e-mod").initial.x3f == (0.3, 0.4)


def test_initial_refuses_bad_filter_vectors_built_in_code():
    from dsclab.design.scenario import Initial
    with pytest.raises(ScenarioError, match=r"^initial\.x2f:"):
        Initial(x2f=(1.0,))
    with pytest.raises(ScenarioError, match=r"^initial\.x3f\[0\]:"):
        Initial(x3f=(math.inf, 0.0))


# --- built-in scenarios ----------------------------------------------------------------

def test_paper_fitted_is_a_builtin_shipped_with_the_package():
    from dsclab.design.scenario import BUILTIN_SCENARIOS
    assert BUILTIN_SCENARIOS == ("paper", "paper-noise-free", "paper-fitted", "figure8",
                                 "waypoints")
    assert (files("dsclab.design") / "scenarios" / "paper-fitted.toml").is_file()
    fitted = Scenario.load("paper-fitted")
    assert fitted.name == "paper-fitted"
    # the paper's reference and initial posture: it is compared with the figures
    assert fitted.reference == Scenario.paper().reference
    assert fitted.initial.robot == Scenario.paper().initial.robot


def test_paper_and_paper_noise_free_do_not_read_the_fitted_file(monkeypatch, tmp_path):
    import dsclab.design.scenario as mod
    fake = tmp_path / "scenarios"
    fake.mkdir()
    (fake / "paper.toml").write_text(PAPER_TOML, encoding="utf-8")
    (fake / "paper-fitted.toml").write_text(PAPER_TOML.replace('name = "paper"',
                                                               'name = "other"'), encoding="utf-8")
    monkeypatch.setattr(mod, "_SCENARIO_DIR", fake)
    assert Scenario.load("paper").name == "paper"
    assert Scenario.load("paper-noise-free").name == "paper-noise-free"
    assert Scenario.load("paper-fitted").name == "other"


@pytest.mark.parametrize("name, kind", [("figure8", "lemniscate"), ("waypoints", "waypoints")])
def test_path_examples_are_builtins_with_the_papers_robot_and_gains(name, kind):
    """figure8 and waypoints ship as files and differ from the paper only in reference and start."""
    assert (files("dsclab.design") / "scenarios" / f"{name}.toml").is_file()
    s, paper = Scenario.load(name), Scenario.paper()
    assert s.name == name and s.reference.to_dict()["kind"] == kind
    assert (s.physical, s.gains, s.disturbance, s.simulation, s.controller) == (
        paper.physical, paper.gains, paper.disturbance, paper.simulation, paper.controller)
    # the reference starts where the path does; the robot starts off it
    assert s.initial.reference == tuple(s.reference.pose(0.0))
    assert s.initial.robot != s.initial.reference[:3]
