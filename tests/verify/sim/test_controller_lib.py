"""casadi.external round trip: the simulator runs the compiled controller a user deploys."""

import numpy as np
import pytest
from dsclab.design import Scenario
from dsclab.design.codegen import render, write
from dsclab.design.errors import ScenarioError
from dsclab.verify import simulate
from dsclab.verify.sim.cbuild import build
from dsclab.verify.sim.controller_lib import load_controller_library


@pytest.fixture(scope="module")
def libs(tmp_path_factory):
    out = {}
    for gains, disc in (("baked", "rk4"), ("runtime", "euler")):
        d = tmp_path_factory.mktemp(f"{gains}_{disc}")
        write(render(Scenario.paper(), gains=gains, discretization=disc), d)
        out[gains] = build(d).shared_object
    return out


def test_library_reports_how_it_was_built(libs):
    baked = load_controller_library(libs["baked"])
    assert baked.discretization == "rk4" and baked.h == 0.001
    np.testing.assert_array_equal(baked.gains, Scenario.paper().gains.vector())
    runtime = load_controller_library(libs["runtime"])
    assert runtime.discretization == "euler" and runtime.gains is None and runtime.h is None


@pytest.mark.parametrize("which, disc", [("baked", "rk4"), ("runtime", "euler")])
def test_external_controller_gives_the_in_process_trace(libs, which, disc):
    """Same trace (≤ 1e-12) as the in-process sampled-data controller, over 20 s with noise."""
    s = Scenario.paper().with_simulation(duration=20.0, discretization=disc)
    ours = simulate(s)
    theirs = simulate(s, controller_lib=libs[which])
    assert theirs.meta["controller_lib"] == str(libs[which])
    for name in ("x1", "x2", "x3", "u", "S1", "ahat"):
        a, b = getattr(ours, name), getattr(theirs, name)
        assert np.max(np.abs(a - b)) <= 1e-12, (name, np.max(np.abs(a - b)))


def test_runtime_library_follows_the_scenario_gains(libs):
    """A runtime-gains library takes the scenario's gains: changing k2 changes the run."""
    s = Scenario.paper().with_simulation(duration=5.0, discretization="euler")
    other = s.replace(gains=s.gains.replace(k2=6.0))
    a = simulate(other, controller_lib=libs["runtime"])
    b = simulate(other)
    c = simulate(s, controller_lib=libs["runtime"])
    assert np.max(np.abs(a.x1 - b.x1)) <= 1e-12
    assert np.max(np.abs(a.x1 - c.x1)) > 1e-6


@pytest.mark.parametrize("change, field", [
    (dict(dt=0.002), "simulation.dt"),
    (dict(discretization="euler"), "simulation.discretization"),
])
def test_mismatch_with_a_baked_library_is_one_line(libs, change, field):
    s = Scenario.paper().with_simulation(discretization="rk4").with_simulation(**change)
    with pytest.raises(ScenarioError, match=field):
        load_controller_library(libs["baked"]).check_scenario(s)


def test_baked_library_rejects_other_gains(libs):
    s = Scenario.paper().with_simulation(discretization="rk4")
    s = s.replace(gains=s.gains.replace(gamma1=3.0))
    with pytest.raises(ScenarioError, match="gains.gamma1"):
        load_controller_library(libs["baked"]).check_scenario(s)


def test_a_library_without_limits_refuses_a_limited_scenario(libs):
    """The clamp is compiled into the library: a scenario with other limits is refused."""
    from dsclab.design.limits import ActuatorLimits
    s = Scenario.paper().with_simulation(discretization="rk4")
    lib = load_controller_library(libs["baked"])
    assert lib.limits == (None, False)
    lib.check_scenario(s)                                    # same (no) limits: accepted
    with pytest.raises(ScenarioError, match="^actuator.u_max: expected none, the voltage"):
        lib.check_scenario(s.replace(actuator=ActuatorLimits(u_max=(12.0, 12.0))))


def test_not_a_controller_library(tmp_path):
    bogus = tmp_path / "libx.so"
    bogus.write_text("not a library")
    with pytest.raises(ScenarioError, match="--controller-lib"):
        load_controller_library(bogus)


@pytest.mark.parametrize("real, int_type, sizes", [("double", "int32", "4-byte casadi_int"),
                                                   ("float", "int64", "4-byte casadi_real")])
def test_a_library_casadi_external_would_misread_is_refused(tmp_path, real, int_type, sizes):
    """casadi.external reads 64-bit ints and doubles: other builds used to crash the process."""
    write(render(Scenario.paper(), real=real, int_type=int_type), tmp_path)
    lib = build(tmp_path).shared_object
    with pytest.raises(ScenarioError, match=f"--controller-lib.*--real double --int int64.*{sizes}"):
        load_controller_library(lib)


def test_the_abi_function_reports_int64_double(libs):
    import ctypes

    from dsclab.design.codegen import ABI_EXTERNAL
    abi = ctypes.CDLL(str(libs["baked"])).dsc_controller_abi
    abi.restype = ctypes.c_int
    assert abi() == ABI_EXTERNAL == 808
