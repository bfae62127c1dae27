"""Generated C compiled with the system compiler: strict flags, agreement with CasADi, harness.

Needs a C compiler (as the rest of the suite does for the compiled rollout).
"""

import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest
from dsclab.design import Scenario
from dsclab.design.codegen import render, write
from dsclab.design.discrete import (controller_init_function, controller_rhs_function,
                                    controller_step_function)
from dsclab.design.functions import plant_function
from dsclab.verify import simulate
from dsclab.verify.sim.cbuild import STRICT_CFLAGS, build, float_error, run_harness

N_POINTS = 1000


def _generate(tmp_path_factory, name, **opts):
    d = tmp_path_factory.mktemp(name)
    write(render(Scenario.paper(), **opts), d)
    return build(d)


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    return _generate(tmp_path_factory, "baked", harness=True)


@pytest.fixture(scope="module")
def runtime(tmp_path_factory):
    return _generate(tmp_path_factory, "runtime", harness=True, gains="runtime",
                     discretization="euler")


@pytest.mark.parametrize("opts", [dict(real="float", harness=True),
                                  dict(real="float", gains="runtime", discretization="euler"),
                                  dict(with_plant=True, discretization="euler"),
                                  dict(int_type="int32", harness=True),
                                  dict(int_type="int32", real="float", gains="runtime",
                                       harness=True)])
def test_generated_code_compiles_under_strict_and_extra_flags(tmp_path, opts):
    """-std=c99 -Wall -Wextra -Werror -pedantic -O2 and -Wmissing-prototypes -Wstrict-prototypes
    -Wshadow -Wconversion, library and harness, every option combination (fixtures too)."""
    write(render(Scenario.paper(), **opts), tmp_path)
    built = build(tmp_path)
    assert built.shared_object.exists() and (built.harness is not None) == opts.get("harness", False)


def test_strict_build_rejects_a_warning(tmp_path):
    """The strict build is not a formality: one unused variable fails it."""
    write(render(Scenario.paper()), tmp_path)
    src = tmp_path / "dsc_controller.c"
    src.write_text(src.read_text() + "\nstatic int unused_fn(void) { int unused_var; return 0; }\n")
    with pytest.raises(RuntimeError, match="unused"):
        build(tmp_path)


def test_extra_flags_reject_a_function_without_prototype(tmp_path):
    """-Wmissing-prototypes is on: a non-static function the header does not declare fails."""
    write(render(Scenario.paper()), tmp_path)
    src = tmp_path / "dsc_controller.c"
    src.write_text(src.read_text() + "\nint undeclared_fn(void) { return 0; }\n")
    with pytest.raises(RuntimeError, match="missing-prototypes"):
        build(tmp_path)
    assert build(tmp_path, cflags=STRICT_CFLAGS).shared_object.exists()   # strict alone: clean


def _random_inputs(rng, n):
    cols = [rng.uniform(-5, 5, (3, n)), rng.uniform(-10, 10, (2, n)), rng.uniform(-3, 3, (2, n)),
            np.vstack([rng.uniform(-5, 5, (3, n)), rng.uniform(0.05, 1.5, (1, n)),
                       rng.uniform(-1, 1, (2, n))]),
            np.vstack([rng.uniform(-10, 10, (4, n)), rng.uniform(0, 20, (4, n))])]
    return cols


def _max_rel(a, b):
    """max |a − b| / max(|b|, 1): relative for large values, absolute below 1."""
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1.0)))


def _compare(lib_fn, py_fn, args):
    n = args[0].shape[1]
    got = lib_fn.map(n).call(args)
    want = py_fn.map(n).call(args)
    return max(_max_rel(np.asarray(g), np.asarray(w)) for g, w in zip(got, want))


def test_compiled_controller_and_plant_agree_with_casadi_at_random_points(baked, runtime, rng):
    """≥ 1000 seeded points: max relative difference ≤ 1e-12 for init, step, rhs and plant."""
    s = Scenario.paper()
    g, h = s.gains.vector(), s.simulation.dt
    args = _random_inputs(rng, N_POINTS)
    lib = str(baked.shared_object)
    worst = {
        "step (baked rk4)": _compare(ca.external("dsc_controller_step", lib),
                                     controller_step_function(discretization="rk4", gains=g, h=h),
                                     args),
        "rhs (baked)": _compare(ca.external("dsc_controller_rhs", lib),
                                controller_rhs_function(gains=g), args),
    }
    gains = np.tile(g[:, None], (1, N_POINTS)) * rng.uniform(0.5, 2.0, (g.size, N_POINTS))
    hh = rng.uniform(1e-4, 1e-2, (1, N_POINTS))
    worst["step (runtime euler)"] = _compare(
        ca.external("dsc_controller_step", str(runtime.shared_object)),
        controller_step_function(discretization="euler"), [*args, gains, hh])
    phys = s.physical.vector()[:, None] * rng.uniform(0.8, 1.2, (22, N_POINTS))
    pargs = [args[0], args[1], args[2], rng.uniform(-24, 24, (2, N_POINTS)),
             rng.uniform(-1, 1, (2, N_POINTS)), phys]
    worst["plant"] = _compare(ca.external("plant_rhs", lib), plant_function(), pargs)
    ahat0 = rng.uniform(0, 20, (4, N_POINTS))
    worst["init (baked)"] = _compare(ca.external("dsc_controller_init", lib),
                                     controller_init_function(gains=g), [*args[:4], ahat0])
    worst["init (runtime)"] = _compare(
        ca.external("dsc_controller_init", str(runtime.shared_object)),
        controller_init_function(), [*args[:4], ahat0, gains])
    assert max(worst.values()) <= 1e-12, worst


def test_agreement_check_detects_a_wrong_gain(baked, rng):
    """The same comparison fails for a controller whose k1 differs by 1e-9 (relative)."""
    s = Scenario.paper()
    g = s.gains.vector().copy()
    g[0] *= 1 + 1e-9
    args = _random_inputs(rng, 50)
    assert _compare(ca.external("dsc_controller_step", str(baked.shared_object)),
                    controller_step_function(discretization="rk4", gains=g, h=s.simulation.dt),
                    args) > 1e-12


@pytest.mark.parametrize("which, discretization", [("baked", "rk4"), ("runtime", "euler")])
def test_harness_csv_equals_dsclab_simulate_noise_off(which, discretization, baked, runtime):
    """The C closed loop and `dsclab simulate --noise off --discretization <same>` agree ≤ 1e-9."""
    built = {"baked": baked, "runtime": runtime}[which]
    c = run_harness(built)
    s = Scenario.load("paper-noise-free").with_simulation(discretization=discretization)
    tr = simulate(s)
    assert c.t.size == tr.t.size == 60001
    np.testing.assert_array_equal(c.t, tr.t)
    for name, a in c.signals().items():
        b = getattr(tr, name)
        assert np.max(np.abs(a - b)) <= 1e-9, (name, np.max(np.abs(a - b)))
    # and the comparison can fail: the continuous-time controller differs by far more
    cont = simulate(Scenario.load("paper-noise-free"))
    assert np.max(np.abs(c.x1 - cont.x1)) > 1e-7


def test_float_code_error_against_double_is_bounded():
    """Single precision, whole loop in float, 60 s: measured 1.9e-3 m, 4.1e-3 V; bound 5x that."""
    e = float_error(Scenario.paper())
    assert 0 < e.max_abs["x1"] < 1e-2
    assert 0 < e.max_abs["u"] < 2e-2
    assert e.max_abs["S1"] < 3e-3
    assert "float vs double" in e.report()


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
def test_make_builds_library_and_runs_the_harness(tmp_path):
    write(render(Scenario.paper().with_simulation(duration=1.0), harness=True), tmp_path)
    proc = subprocess.run(["make", "-C", str(tmp_path),
                           "CFLAGS=-std=c99 -O2 -Wall -Wextra -Werror -pedantic "
                           "-Wmissing-prototypes -Wstrict-prototypes -Wshadow -Wconversion"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    for name in ("libdsc.a", "libdsc.so", "closed_loop", "closed_loop.csv"):
        assert (tmp_path / name).exists(), name
    rows = (tmp_path / "closed_loop.csv").read_text().splitlines()
    assert len(rows) == 1 + 1001 and rows[0].startswith("t,x,y,theta")


@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake is not installed")
def test_cmake_builds_library_and_harness(tmp_path):
    src = tmp_path / "src"
    write(render(Scenario.paper().with_simulation(duration=0.5), harness=True), src)
    b = tmp_path / "build"
    for cmd in (["cmake", "-S", str(src), "-B", str(b)], ["cmake", "--build", str(b)]):
        proc = subprocess.run(cmd, capture_output=True, text=True)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    proc = subprocess.run([str(b / "closed_loop"), str(tmp_path / "o.csv")],
                          capture_output=True, text=True)
    assert proc.returncode == 0 and (tmp_path / "o.csv").read_text().count("\n") == 502
