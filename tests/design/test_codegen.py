"""Generated C sources: contents, determinism, no heap, documented headers, safe writing."""

import json
import re
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from dsclab.design import Scenario
from dsclab.design.codegen import (FileExistsInOutput, in_place_safe, operation_count, render,
                                   returns_only_zero, static_mutable_data, write)
from dsclab.design.discrete import controller_init_function, controller_step_function
from dsclab.design.functions import initial_state_function, plant_function

HEAP = re.compile(r"\b(malloc|calloc|realloc|free)\s*\(")


def heap_calls(text: str) -> list[str]:
    """Heap-allocation calls in C source text."""
    return HEAP.findall(text)


@pytest.fixture(scope="module")
def full():
    return render(Scenario.paper(), harness=True)


def test_files_of_each_option_set(full):
    assert set(full.files) == {"dsc_controller.c", "dsc_controller.h", "plant_rhs.c",
                               "plant_rhs.h", "dsc_reference.c", "dsc_reference.h",
                               "closed_loop.c", "README.md", "Makefile", "CMakeLists.txt"}
    only = render(Scenario.paper())
    assert set(only.files) == {"dsc_controller.c", "dsc_controller.h", "README.md", "Makefile",
                               "CMakeLists.txt"}
    assert "plant_rhs.c" in render(Scenario.paper(), with_plant=True).files
    cas = render(Scenario.paper(), casadi_files=True)
    assert set(cas.files) - set(only.files) == {"dsc_controller_step.casadi",
                                                  "dsc_controller_init.casadi"}
    assert "plant_rhs.casadi" in render(Scenario.paper(), with_plant=True,
                                        casadi_files=True).files
    # the C files do not depend on --casadi
    assert all(cas.files[n] == only.files[n] for n in only.files if n != "README.md")


@pytest.mark.parametrize("opts", [dict(harness=True, casadi_files=True),
                                  dict(gains="runtime", real="float", discretization="euler",
                                       int_type="int32", harness=True)])
def test_no_heap_allocation_in_generated_sources(opts):
    """The generated C never calls malloc/calloc/realloc/free."""
    g = render(Scenario.paper(), **opts)
    for name, text in g.files.items():
        assert heap_calls(text) == [], name


def test_heap_detector_finds_a_malloc():
    """The detector of the previous test is not blind."""
    assert heap_calls("double *w = malloc(8 * n); free (w);") == ["malloc", "free"]
    assert heap_calls("casadi_free_mem(x);") == []


def test_same_options_give_byte_identical_files_across_processes(full):
    """Determinism: a fresh interpreter renders the same bytes (same hash)."""
    code = ("from dsclab.design.codegen import render; from dsclab.design import Scenario; "
            "print(render(Scenario.paper(), harness=True).sha256)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == full.sha256


def test_hash_changes_with_any_option_or_gain(full):
    s = Scenario.paper()
    hashes = {full.sha256,
              render(s, harness=True, discretization="euler").sha256,
              render(s, harness=True, real="float").sha256,
              render(s, harness=True, gains="runtime").sha256,
              render(s, harness=True, int_type="int32").sha256,
              render(s, harness=True, casadi_files=True).sha256,
              render(s.replace(gains=s.gains.replace(k1=s.gains.k1 * (1 + 1e-12))),
                     harness=True).sha256}
    assert len(hashes) == 7


def test_header_documents_inputs_outputs_units_and_work_sizes(full):
    h = full.files["dsc_controller.h"]
    for needle in ("x1", "[rad/s]", "[A]", "[V]", "dsc_controller_step_SZ_W", "rk4",
                   "NULL pointer skips", "k1 = 3.0", "dsc_controller_step_work"):
        assert needle in h, needle
    runtime = render(Scenario.paper(), gains="runtime").files["dsc_controller.h"]
    assert "gains    [17] gains, in this order: k1, k2, k3" in runtime
    assert "h        [1] sample period [s]" in runtime
    assert "#ifndef DSC_CONTROLLER_H" in h


def _flat(text: str) -> str:
    """Text with comment continuation marks, Markdown indents and line breaks folded into spaces."""
    return " ".join(re.sub(r"\n[ \t]*\*?[ \t]*", " ", text).split())


def test_header_documents_init_aliasing_return_codes_and_threads(full):
    h = _flat(full.files["dsc_controller.h"])
    for needle in ("dsc_controller_init", "x2f(0) = xbar2(0) of (16)", "x3f(0) = xbar3(0) of (23)",
                   "set xc0[0..3] = 0 after the call", "ahat0    [4]", "xc0      [8]",
                   "res[1] == arg[4] (xc_next == xc) is allowed", "Return codes: Every function "
                   "returns 0", "No static or global mutable data", "re-entrant",
                   "casadi_int is long long int", "int dsc_controller_init(const casadi_real"):
        assert _flat(needle) in h, needle
    readme = _flat(full.files["README.md"])
    for needle in ("**Aliasing.** dsc_controller_step may update the state in place",
                   "**Return codes.**", "**Threads, interrupts, re-entrancy.**",
                   "`xc[0..3] = 0`", "`casadi_int` is `long long int`", "dsclab codegen --casadi"):
        assert needle in readme, needle


def _c_example(readme: str) -> str:
    return re.search(r"```c\n(.*?)```", readme, re.S).group(1)


@pytest.mark.parametrize("gains", ["baked", "runtime"])
def test_readme_has_a_complete_c_example(gains):
    """init once, then step in a loop; sizes from the *_SZ_* macros; 30-50 lines."""
    readme = render(Scenario.paper(), gains=gains).files["README.md"]
    ex = _c_example(readme)
    assert 30 <= ex.count("\n") <= 50
    for needle in ('#include "dsc_controller.h"', "dsc_controller_init(init_arg, init_res",
                   "for (;;)", "dsc_controller_step(arg, res", "dsc_controller_step_SZ_ARG",
                   "dsc_controller_init_SZ_RES", "dsc_controller_step_SZ_W", "int main(void)"):
        assert needle in ex, needle
    assert ("&h" in ex) == (gains == "runtime")


def test_each_c_file_includes_its_own_header(full):
    for name in ("dsc_controller", "plant_rhs", "dsc_reference"):
        src = full.files[f"{name}.c"]
        assert f'#include "{name}.h"' in src, name
        # before CasADi's definitions of casadi_real / casadi_int
        assert src.index(f'#include "{name}.h"') < src.index("#ifndef casadi_real"), name


@pytest.mark.parametrize("int_type, ctype", [("int64", "long long int"), ("int32", "int32_t")])
def test_int_option_sets_casadi_int(int_type, ctype):
    g = render(Scenario.paper(), harness=True, int_type=int_type)
    for name in ("dsc_controller", "plant_rhs", "dsc_reference"):
        for ext in (".c", ".h"):
            assert f"#define casadi_int {ctype}\n" in g.files[name + ext], name + ext
        assert ("#include <stdint.h>" in g.files[name + ".h"]) == (int_type == "int32")
    assert f"int={int_type}" in g.files["dsc_controller.c"].splitlines()[0]


def test_generated_code_keeps_no_mutable_static_data_and_returns_only_zero():
    """The facts the header states about threads and return codes, for every option set."""
    for opts in (dict(harness=True), dict(harness=True, gains="runtime", real="float",
                                          discretization="euler", int_type="int32")):
        g = render(Scenario.paper(), **opts)
        for name in ("dsc_controller.c", "plant_rhs.c", "dsc_reference.c"):
            assert static_mutable_data(g.files[name]) == [], name
            assert returns_only_zero(g.files[name]), name
    # the detectors are not blind
    src = render(Scenario.paper()).files["dsc_controller.c"]
    assert static_mutable_data(src.replace("static const casadi_int casadi_s0",
                                           "static casadi_int casadi_s0", 1))
    assert not returns_only_zero(src.replace("  return 0;\n}", "  return 1;\n}", 1))


@pytest.mark.parametrize("gains", ["baked", "runtime"])
@pytest.mark.parametrize("discretization", ["euler", "rk4"])
def test_step_reads_each_entry_of_xc_before_writing_it_in_xc_next(gains, discretization):
    """The instruction order that makes the in-place update (res[1] == arg[4]) safe."""
    s = Scenario.paper()
    g, h = (s.gains.vector(), s.simulation.dt) if gains == "baked" else (None, None)
    step = controller_step_function(discretization=discretization, gains=g, h=h)
    assert in_place_safe(step, "xc", "xc_next")
    assert render(s, gains=gains, discretization=discretization).stats["in_place"]
    # the check is not blind: a swap writes y[0] before it reads x[0]
    x = ca.SX.sym("x", 2)
    assert not in_place_safe(ca.Function("swap", [x], [x[::-1]], ["x"], ["y"]), "x", "y")


def test_init_function_is_the_simulators_initial_state(rng):
    """dsc_controller_init (baked and runtime) = initial_state_function, ≤ 1e-12 at 200 points."""
    s = Scenario.paper()
    g = s.gains.vector()
    n = 200
    args = [rng.uniform(-5, 5, (3, n)), rng.uniform(-10, 10, (2, n)), rng.uniform(-3, 3, (2, n)),
            np.vstack([rng.uniform(-5, 5, (3, n)), rng.uniform(0.05, 1.5, (1, n)),
                       rng.uniform(-1, 1, (2, n))]), rng.uniform(0, 20, (4, n))]
    want = np.asarray(initial_state_function().map(n)(*args, np.tile(g[:, None], (1, n))))
    baked = np.asarray(controller_init_function(gains=g).map(n)(*args))
    runtime = np.asarray(controller_init_function().map(n)(*args, np.tile(g[:, None], (1, n))))
    scale = np.maximum(np.abs(want), 1.0)
    assert np.max(np.abs(baked - want) / scale) <= 1e-12
    assert np.max(np.abs(runtime - want) / scale) <= 1e-12
    assert controller_init_function(gains=g).name_in() == ["x1", "x2", "x3", "ref", "ahat0"]


_LOADER = """
import json, sys
import casadi, numpy as np
spec = json.load(open(sys.argv[1]))
out = {}
for name, args in spec.items():
    f = casadi.Function.load(name + ".casadi")
    res = f.call([casadi.DM(np.array(a)) for a in args])
    out[name] = [np.asarray(r).tolist() for r in res]
out["_dsclab_imported"] = any(m.split(".")[0] == "dsclab" for m in sys.modules)
json.dump(out, open(sys.argv[2], "w"))
"""


def test_casadi_files_load_without_dsclab_and_agree(tmp_path, rng):
    """casadi.Function.load in a fresh process that never imports dsclab; rtol 1e-12."""
    g = render(Scenario.paper(), with_plant=True, casadi_files=True)
    write(g, tmp_path)
    manifest = (tmp_path / "MANIFEST.sha256").read_text()
    s = Scenario.paper()
    fns = {"dsc_controller_step": controller_step_function(gains=s.gains.vector(),
                                                           h=s.simulation.dt),
           "dsc_controller_init": controller_init_function(gains=s.gains.vector()),
           "plant_rhs": plant_function()}
    spec = {}
    for name, fn in fns.items():
        assert f"  {name}.casadi\n" in manifest
        spec[name] = [rng.uniform(-2, 2, (fn.size1_in(i), 1)).tolist() for i in range(fn.n_in())]
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    (tmp_path / "load.py").write_text(_LOADER)
    subprocess.run([sys.executable, "load.py", "spec.json", "out.json"], cwd=tmp_path,
                   check=True, capture_output=True, text=True)
    out = json.loads((tmp_path / "out.json").read_text())
    assert out.pop("_dsclab_imported") is False
    for name, fn in fns.items():
        want = fn.call([ca.DM(np.array(a)) for a in spec[name]])
        assert len(out[name]) == fn.n_out()
        for got, w in zip(out[name], want):
            np.testing.assert_allclose(np.asarray(got), np.asarray(w), rtol=1e-12, atol=0)


def test_no_machine_paths_or_dates_in_generated_files(full):
    for name, text in full.files.items():
        assert "/tmp" not in text and "/home" not in text, name
        assert not re.search(r"\b20\d\d-\d\d-\d\d\b", text), name


def test_write_refuses_to_overwrite_without_force(tmp_path, full):
    out = tmp_path / "new" / "dir"
    paths = write(full, out)
    assert (out / "MANIFEST.sha256").read_text() == full.manifest
    assert set(paths) == set(full.files) | {"MANIFEST.sha256"}
    (out / "dsc_controller.c").write_text("edited")
    with pytest.raises(FileExistsInOutput, match="--force"):
        write(full, out)
    assert (out / "dsc_controller.c").read_text() == "edited"
    write(full, out, force=True)
    assert (out / "dsc_controller.c").read_text() == full.files["dsc_controller.c"]


def test_operation_count_counts_arithmetic_only():
    import casadi as ca
    x = ca.SX.sym("x", 2)
    f = ca.Function("f", [x], [ca.sqrt(x[0] * x[1]) + 2.0])
    c = operation_count(f)
    assert (c["flops"], c["transcendental"]) == (3, 1)


@pytest.mark.parametrize("kwargs, needle", [
    ({"gains": "static"}, "gains"), ({"real": "half"}, "real"),
    ({"discretization": "bdf"}, "discretization"), ({"int_type": "int16"}, "int_type")])
def test_bad_render_options_name_the_argument(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        render(Scenario.paper(), **kwargs)


def _fitted_like(**filters):
    """paper-noise-free, 2 s, sampled-data RK4 controller (the harness's loop), with every
    initial field set (as paper-fitted sets them)."""
    import dataclasses
    s = Scenario.load("paper-noise-free").with_simulation(duration=2.0, discretization="rk4")
    ini = dataclasses.replace(s.initial, wheel_velocity=(0.3, -0.2), current=(0.5, -0.4),
                              ahat=(1.0, 2.0, 1e-3, 1e-5), **filters)
    return s.replace(initial=ini)


@pytest.mark.parametrize("filters", [{"x3f": (0.0, 0.0)}, {"x2f": (-3.5, 6.7)},
                                     {"x2f": (-3.5, 6.7), "x3f": (-8.0, 14.0)}],
                         ids=["x3f", "x2f", "both"])
@pytest.mark.parametrize("gains", ["baked", "runtime"])
def test_harness_starts_from_the_scenario_filter_states(tmp_path, filters, gains):
    """With initial.x2f / initial.x3f set, the C closed loop starts from the xc(0) that
    `simulate --noise off --discretization rk4` starts from and agrees with it ≤ 1e-9
    (the tolerance of the paper scenario's agreement test); without the override it would not."""
    from dsclab.verify import simulate
    from dsclab.verify.sim.cbuild import build, run_harness
    s = _fitted_like(**filters)
    g = render(s, harness=True, gains=gains)
    src = g.files["closed_loop.c"]
    assert "XF0[4]" in src and "xc[i] = XF0[i]" in src
    assert "initial." + ", initial.".join(filters) in src       # the header says which fields
    assert "This scenario sets `initial." in g.files["README.md"]
    write(g, tmp_path)
    c = run_harness(build(tmp_path))
    tr = simulate(s)
    np.testing.assert_array_equal(c.t, tr.t)
    for name, a in c.signals().items():
        b = getattr(tr, name)
        assert np.max(np.abs(a - b)) <= 1e-9, (name, np.max(np.abs(a - b)))
    # the override matters: the default filter states give another first voltage
    plain = simulate(s.replace(initial=_fitted_like().initial))
    assert np.max(np.abs(plain.u[:, 0] - c.u[:, 0])) > 1e-3


def test_harness_without_filter_fields_keeps_the_init_function_state():
    g = render(_fitted_like(), harness=True)
    src = g.files["closed_loop.c"]
    assert "XF0" not in src and "This scenario sets" not in g.files["README.md"]
    # z(0), ia(0) and ahat(0) come from the scenario
    assert "0.3, -0.2, 0.5, -0.4" in src and "{1.0, 2.0, 0.001, 1e-05}" in src


def test_harness_of_the_shipped_fitted_scenario_agrees_with_simulate(tmp_path):
    """`dsclab codegen --scenario paper-fitted --harness` and `dsclab simulate --scenario
    paper-fitted --noise off --integrator rk4 --discretization rk4`: ≤ 1e-9 over the run,
    whatever initial fields (x2f, x3f, z, ia, â) the fit wrote.  The fitted constants make
    the first 25 ms a violent transient (hundreds of volts) that the sampled-data controller
    at the fit's own 0.5 ms step does not survive, so the harness runs at 0.25 ms, over
    the first 2 s (where the initial fields matter)."""
    from dsclab.verify import simulate
    from dsclab.verify.sim.cbuild import build, run_harness
    s = Scenario.load("paper-fitted").with_noise(False).with_simulation(
        integrator="rk4", discretization="rk4", dt=2.5e-4, duration=2.0)
    write(render(s, harness=True), tmp_path)
    c = run_harness(build(tmp_path))
    tr = simulate(s)
    np.testing.assert_array_equal(c.t, tr.t)
    for name, a in c.signals().items():
        b = getattr(tr, name)
        assert np.max(np.abs(a - b)) <= 1e-9, (name, np.max(np.abs(a - b)))


# --- actuator limits ----------------------------------------------------------------------

def _limited(**kw):
    from dsclab.design.limits import ActuatorLimits
    return Scenario.paper().replace(actuator=ActuatorLimits(**kw))


def test_header_documents_the_clamp_with_its_values(full):
    hdr = _flat(full.files["dsc_controller.h"])
    assert "Actuator limits: none in this scenario" in hdr
    g = render(_limited(u_max=(12.0, 24.0), i_max=(3.0, 4.0), freeze_adaptation=True),
               harness=True)
    hdr = _flat(g.files["dsc_controller.h"])
    assert "u_max = (12.0, 24.0) V" in hdr and "Anti-windup (freeze_adaptation)" in hdr
    assert "i_max = (3.0, 4.0) A" in hdr and "NOT done by this controller" in hdr
    assert "Theorem 1" in hdr
    assert "i_max = (3.0, 4.0) A" in _flat(g.files["plant_rhs.h"])
    assert g.sha256 != full.sha256
    assert (render(_limited(u_max=(12.0, 12.0))).files["dsc_controller.c"]
            != render(_limited(u_max=(12.0, 13.0))).files["dsc_controller.c"])


@pytest.mark.slow
@pytest.mark.parametrize("freeze", [False, True], ids=["clamp", "clamp+freeze"])
def test_harness_with_u_max_12_agrees_with_simulate_and_stays_within_12_V(tmp_path, freeze):
    """`dsclab codegen --harness` and `dsclab simulate --noise off --integrator rk4
    --discretization rk4` on the paper scenario with [actuator] u_max = [12, 12]: ≤ 1e-9 over
    the whole 60 s (the tolerance of the other harness tests; seen: ~1e-14), every sample of
    u within ±12 V in both, and the clamp active at the start (the unclamped loop asks for
    26.3 V): without the clamp the C run would differ."""
    from dsclab.verify import simulate
    from dsclab.verify.sim.cbuild import build, run_harness
    s = _limited(u_max=(12.0, 12.0), freeze_adaptation=freeze).with_noise(False)
    s = s.with_simulation(integrator="rk4", discretization="rk4")
    write(render(s, harness=True), tmp_path)
    c = run_harness(build(tmp_path))
    tr = simulate(s)
    np.testing.assert_array_equal(c.t, tr.t)
    for name, a in c.signals().items():
        b = getattr(tr, name)
        assert np.max(np.abs(a - b)) <= 1e-9, (name, np.max(np.abs(a - b)))
    assert np.max(np.abs(c.u)) <= 12.0 and np.max(np.abs(tr.u)) <= 12.0
    assert tr.meta["limits"]["any_voltage"]["samples"] > 0
    assert np.max(np.abs(c.u[:, 0])) == 12.0
