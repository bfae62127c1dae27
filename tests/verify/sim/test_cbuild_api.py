"""The C API as a user meets it: the README example, in-place updates, ``--int``, zero filters.

Needs a C compiler.  Every program here is built with the strict and the
extra warning flags (``-Werror``), the way ``dsclab.verify.sim.cbuild.build``
builds the library.
"""

import re
import subprocess

import numpy as np
import pytest
from dsclab.design import Scenario
from dsclab.design.codegen import render, write
from dsclab.design.discrete import controller_step_function
from dsclab.design.initial import initial_state
from dsclab.verify import simulate
from dsclab.verify.sim.cbuild import EXTRA_CFLAGS, STRICT_CFLAGS, build, run_harness
from dsclab.design.compile import find_compiler

FLAGS = [*STRICT_CFLAGS, *EXTRA_CFLAGS]
LIB = ["dsc_controller.c", "plant_rhs.c", "dsc_reference.c"]


def _cc(directory, sources, exe, flags=FLAGS):
    cc = find_compiler()
    proc = subprocess.run([cc, *flags, *sources, "-o", exe, "-lm"], cwd=directory,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return directory / exe


def _run(exe, *args):
    proc = subprocess.run([str(exe), *map(str, args)], cwd=exe.parent, capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def _lits(values, *, cast=False):
    pre = "(casadi_real)" if cast else ""
    return "{" + ", ".join(pre + repr(float(v)) for v in values) + "}"


# ---------------------------------------------------------------- the README example

# The robot of the README example, simulated: plant (6)-(8) and reference robot (9)
# integrated over h by one RK4 step with u held, as closed_loop.c and dsclab simulate do.
ROBOT_SIM = r"""
#include <stdio.h>
#include "dsc_controller.h"
#include "plant_rhs.h"
#include "dsc_reference.h"

int robot_read(casadi_real x1[3], casadi_real x2[2], casadi_real x3[2]);
void robot_reference(casadi_real ref[6]);
void robot_apply(const casadi_real u[2]);
void robot_wait(void);

#define NZ 10
static const casadi_real H = @H@;
static const casadi_real PHYS[22] = @PHYS@;
static casadi_real z[NZ] = @Z0@;
static casadi_real uh[2];
static long k = 0;
static FILE *out = 0;

static void rhs(casadi_real t, const casadi_real *s, casadi_real *ds) {
  const casadi_real tau[2] = {0, 0};
  const casadi_real *parg[6];
  casadi_real *pres[3];
  const casadi_real *rarg[2];
  casadi_real *rres[2];
  parg[0] = s; parg[1] = s + 3; parg[2] = s + 5; parg[3] = uh; parg[4] = tau; parg[5] = PHYS;
  pres[0] = ds; pres[1] = ds + 3; pres[2] = ds + 5;
  plant_rhs(parg, pres, 0, 0, 0);
  rarg[0] = &t; rarg[1] = s + 7; rres[0] = 0; rres[1] = ds + 7;
  dsc_reference(rarg, rres, 0, 0, 0);
}

int robot_read(casadi_real x1[3], casadi_real x2[2], casadi_real x3[2]) {
  int i;
  if (k > @N_STEPS@L) { fclose(out); return 1; }
  if (!out) out = fopen("example.csv", "w");
  for (i = 0; i < 3; ++i) x1[i] = z[i];
  for (i = 0; i < 2; ++i) { x2[i] = z[3 + i]; x3[i] = z[5 + i]; }
  return 0;
}

void robot_reference(casadi_real ref[6]) {
  casadi_real t = (casadi_real)k * H;
  const casadi_real *rarg[2];
  casadi_real *rres[2];
  int i;
  rarg[0] = &t; rarg[1] = z + 7; rres[0] = ref + 3; rres[1] = 0;
  dsc_reference(rarg, rres, 0, 0, 0);
  for (i = 0; i < 3; ++i) ref[i] = z[7 + i];
}

void robot_apply(const casadi_real u[2]) {
  int i;
  uh[0] = u[0]; uh[1] = u[1];
  fprintf(out, "%.17g", (double)k * (double)H);
  for (i = 0; i < 7; ++i) fprintf(out, ",%.17g", (double)z[i]);
  fprintf(out, ",%.17g,%.17g\n", (double)u[0], (double)u[1]);
}

void robot_wait(void) {
  casadi_real t = (casadi_real)k * H, s[NZ], k1[NZ], k2[NZ], k3[NZ], k4[NZ];
  int i;
  rhs(t, z, k1);
  for (i = 0; i < NZ; ++i) s[i] = z[i] + H / 2 * k1[i];
  rhs(t + H / 2, s, k2);
  for (i = 0; i < NZ; ++i) s[i] = z[i] + H / 2 * k2[i];
  rhs(t + H / 2, s, k3);
  for (i = 0; i < NZ; ++i) s[i] = z[i] + H * k3[i];
  rhs(t + H, s, k4);
  for (i = 0; i < NZ; ++i) z[i] = z[i] + H / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
  ++k;
}
"""

ZERO_FILTERS = "/* xc[0] = xc[1] = xc[2] = xc[3] = 0;   <- filters from zero instead */"


def readme_example(readme: str) -> str:
    """The fenced C block of the generated README."""
    return re.search(r"```c\n(.*?)```", readme, re.S).group(1)


def _run_example(directory, scenario, *, edit=lambda s: s, **opts):
    """Generate, compile the README example with the simulated robot, run it: (t, x, u)."""
    gen = render(scenario, harness=True, **opts)
    write(gen, directory)
    (directory / "main.c").write_text(edit(readme_example(gen.files["README.md"])))
    cast = opts.get("real") == "float"
    sub = {"H": ("(casadi_real)" if cast else "") + repr(float(scenario.simulation.dt)),
           "PHYS": _lits(scenario.physical.vector(), cast=cast),
           "Z0": _lits(initial_state(scenario)[:10], cast=cast),
           "N_STEPS": scenario.simulation.n_steps}
    robot = ROBOT_SIM
    for key, value in sub.items():
        robot = robot.replace(f"@{key}@", str(value))
    (directory / "robot.c").write_text(robot)
    _run(_cc(directory, ["main.c", "robot.c", *LIB], "example"))
    a = np.loadtxt(directory / "example.csv", delimiter=",", ndmin=2).T
    return a[0], a[1:8], a[8:10]


@pytest.mark.parametrize("gains, discretization", [("baked", "rk4"), ("runtime", "euler")])
def test_readme_example_matches_dsclab_simulate(tmp_path, gains, discretization):
    """The C program of README.md, written only from the header, equals the simulator ≤ 1e-9.

    Measured: 0 (bit-identical) on x1, x2, x3 and u over 5 s (5001 samples).
    """
    s = Scenario.load("paper-noise-free").with_simulation(duration=5.0,
                                                          discretization=discretization)
    t, x, u = _run_example(tmp_path, s, gains=gains, discretization=discretization)
    tr = simulate(s)
    assert t.size == tr.t.size == 5001
    np.testing.assert_allclose(t, tr.t, rtol=0, atol=1e-12)
    err = {"x": np.max(np.abs(x - np.vstack([tr.x1, tr.x2, tr.x3]))),
           "u": np.max(np.abs(u - tr.u))}
    assert max(err.values()) <= 1e-9, err
    # the comparison can fail: the continuous-time controller differs by far more
    cont = simulate(Scenario.load("paper-noise-free").with_simulation(duration=5.0))
    assert np.max(np.abs(u - cont.u)) > 1e-7


def test_readme_example_without_in_place_update_matches_too(tmp_path, monkeypatch):
    """Were CasADi to write xc_next before reading all of xc, header and README would say so
    and the example would copy through a second array; that variant runs the same loop."""
    from dsclab.design import codegen
    monkeypatch.setattr(codegen, "in_place_safe", lambda *args: False)
    s = Scenario.load("paper-noise-free").with_simulation(duration=1.0, discretization="rk4")
    gen = render(s)
    header = " ".join(re.sub(r"\n \*", " ", gen.files["dsc_controller.h"]).split())
    assert "Aliasing: In-place update is NOT allowed" in header
    assert "memcpy(xc, xc_next, sizeof xc);" in readme_example(gen.files["README.md"])
    t, x, u = _run_example(tmp_path, s)
    tr = simulate(s)
    assert np.max(np.abs(u - tr.u)) <= 1e-9 and np.max(np.abs(x[:3] - tr.x1)) <= 1e-9


def test_readme_example_compiles_and_runs_in_float(tmp_path):
    s = Scenario.load("paper-noise-free").with_simulation(duration=1.0)
    t, x, u = _run_example(tmp_path, s, gains="runtime", real="float")
    assert t.size == 1001 and np.all(np.isfinite(u))


def test_documented_zero_filter_start(tmp_path):
    """``xc[0..3] = 0`` after dsc_controller_init starts the step from x2f = x3f = 0."""
    s = Scenario.load("paper-noise-free").with_simulation(duration=0.01)
    _, x0, u_init = _run_example(tmp_path / "init", s)
    _, x, u_zero = _run_example(tmp_path / "zero", s, edit=lambda c: c.replace(
        ZERO_FILTERS, "xc[0] = xc[1] = xc[2] = xc[3] = 0;"))
    step = controller_step_function(gains=s.gains.vector(), h=s.simulation.dt)
    z0 = initial_state(s)
    ref0 = [*z0[7:10], *s.reference.evaluate(0.0)]
    want = np.asarray(step(x[0:3, 0], x[3:5, 0], x[5:7, 0], ref0,
                           [0, 0, 0, 0, *s.initial.ahat])[0]).ravel()
    np.testing.assert_allclose(u_zero[:, 0], want, rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(u_zero[:, 0] - u_init[:, 0])) > 1e-3   # a different start


# ---------------------------------------------------------------- in-place update

ALIAS_DRIVER = r"""
#include <stdio.h>
#include <string.h>
#include "dsc_controller.h"

static unsigned long seed = 12345UL;
static double uniform(double a, double b) {
  seed = seed * 6364136223846793005UL + 1442695040888963407UL;
  return a + (b - a) * (double)(seed >> 11) / 9007199254740992.0;
}

int main(void) {
  casadi_real x1[3], x2[2], x3[2], ref[6], xa[8], xb[8], xn[8], ua[2], ub[2];
  const casadi_real ahat0[4] = {1, 2, 3, 4};
@GAINS@
  const casadi_real *iarg[dsc_controller_init_SZ_ARG] = {@INIT_ARGS@};
  casadi_real *ires[dsc_controller_init_SZ_RES] = {xa};
  const casadi_real *aarg[dsc_controller_step_SZ_ARG] = {@STEP_ARGS_A@};
  const casadi_real *barg[dsc_controller_step_SZ_ARG] = {@STEP_ARGS_B@};
  casadi_real *ares[dsc_controller_step_SZ_RES] = {ua, xa};   /* in place */
  casadi_real *bres[dsc_controller_step_SZ_RES] = {ub, xn};   /* out of place, then copied */
  long k, differ = 0;
  int i;
  for (i = 0; i < 3; ++i) x1[i] = uniform(-5, 5);
  for (i = 0; i < 2; ++i) { x2[i] = uniform(-10, 10); x3[i] = uniform(-3, 3); }
  for (i = 0; i < 6; ++i) ref[i] = uniform(-1, 1);
  if (dsc_controller_init(iarg, ires, 0, 0, 0)) return 2;
  memcpy(xb, xa, sizeof xa);
  for (k = 0; k < @N@; ++k) {
    for (i = 0; i < 3; ++i) x1[i] = uniform(-5, 5);
    for (i = 0; i < 2; ++i) { x2[i] = uniform(-10, 10); x3[i] = uniform(-3, 3); }
    for (i = 0; i < 3; ++i) ref[i] = uniform(-5, 5);
    ref[3] = uniform(0.05, 1.5); ref[4] = uniform(-1, 1); ref[5] = uniform(-1, 1);
    if (dsc_controller_step(aarg, ares, 0, 0, 0)) return 2;
    if (dsc_controller_step(barg, bres, 0, 0, 0)) return 2;
    memcpy(xb, xn, sizeof xn);
    if (memcmp(xa, xb, sizeof xa) || memcmp(ua, ub, sizeof ua)) ++differ;
  }
  printf("%ld %.17g %.17g\n", differ, (double)xa[4], (double)xb[4]);
  return 0;
}
"""


@pytest.mark.parametrize("gains, discretization", [("baked", "rk4"), ("runtime", "euler")])
def test_in_place_step_equals_out_of_place_over_many_steps(tmp_path, gains, discretization):
    """res[1] == arg[4] (as the header allows) gives the same bits as a separate xc_next.

    10000 steps at pseudo-random measurements and references, the state carried over.
    """
    gen = render(Scenario.paper(), gains=gains, discretization=discretization)
    assert gen.stats["in_place"]      # what the header states; the C run checks it
    write(gen, tmp_path)
    runtime = gains == "runtime"
    s = Scenario.paper()
    tail = ", gains, &h" if runtime else ""
    sub = {"GAINS": (f"  const casadi_real gains[17] = {_lits(s.gains.vector())}, "
                     f"h = {s.simulation.dt!r};") if runtime else "",
           "INIT_ARGS": "x1, x2, x3, ref, ahat0" + (", gains" if runtime else ""),
           "STEP_ARGS_A": "x1, x2, x3, ref, xa" + tail, "STEP_ARGS_B": "x1, x2, x3, ref, xb" + tail,
           "N": "10000"}
    src = ALIAS_DRIVER
    for key, value in sub.items():
        src = src.replace(f"@{key}@", value)
    (tmp_path / "alias.c").write_text(src)
    differ, a, b = _run(_cc(tmp_path, ["alias.c", "dsc_controller.c"], "alias")).split()
    assert int(differ) == 0 and a == b
    assert float(a) != 1.0            # the estimates moved: the state is really carried over


SWAP_DRIVER = r"""
#include <stdio.h>
#include "swap.h"
int main(void) {
  casadi_real a[2] = {1, 2}, b[2] = {1, 2}, n[2];
  const casadi_real *aarg[1] = {a}, *barg[1] = {b};
  casadi_real *ares[1] = {a}, *bres[1] = {n};
  int k;
  for (k = 0; k < 3; ++k) {
    if (swap(aarg, ares, 0, 0, 0) || swap(barg, bres, 0, 0, 0)) return 2;
    b[0] = n[0]; b[1] = n[1];
  }
  printf("%g %g %g %g\n", (double)a[0], (double)a[1], (double)b[0], (double)b[1]);
  return 0;
}
"""


def test_in_place_check_detects_an_unsafe_function(tmp_path):
    """The same comparison fails for CasADi code that writes an output before reading all inputs."""
    import casadi as ca
    from dsclab.design.codegen import in_place_safe
    x = ca.SX.sym("x", 2)
    swap = ca.Function("swap", [x], [ca.vertcat(x[1], x[0] + x[1])], ["x"], ["y"])
    assert not in_place_safe(swap, "x", "y")
    gen = ca.CodeGenerator("swap.c", {"with_header": True})
    gen.add(swap)
    gen.generate(str(tmp_path) + "/")
    (tmp_path / "driver.c").write_text(SWAP_DRIVER)
    out = _run(_cc(tmp_path, ["driver.c", "swap.c"], "swap", flags=["-std=c99", "-O2"])).split()
    in_place, out_of_place = out[:2], out[2:]
    assert in_place != out_of_place


# ---------------------------------------------------------------- --int

SIZES = r"""
#include <stdio.h>
#include "dsc_controller.h"
int main(void) {
  printf("%d %d\n", (int)sizeof(casadi_int), dsc_controller_casadi_int_size());
  return 0;
}
"""


def test_int32_and_int64_builds_run_the_same_closed_loop(tmp_path):
    """--int int32 and int64: both build clean, report their casadi_int size, give equal CSVs."""
    s = Scenario.paper().with_simulation(duration=2.0)
    csv = {}
    for int_type, size in (("int32", "4 4"), ("int64", "8 8")):
        d = tmp_path / int_type
        write(render(s, harness=True, int_type=int_type), d)
        (d / "sizes.c").write_text(SIZES)
        assert _run(_cc(d, ["sizes.c", "dsc_controller.c"], "sizes")).split() == size.split()
        csv[int_type] = run_harness(build(d)).path.read_text()
    assert csv["int32"] == csv["int64"] and csv["int32"].count("\n") == 2002
