"""C code for the controller (and the plant, and a closed-loop harness), from the same Functions.

:func:`render` turns the CasADi Functions of :mod:`dsclab.design.discrete`
and :mod:`dsclab.design.functions` into C sources with CasADi's code
generator, adds documented headers and build files, and returns them as a
mapping file name → text.  Nothing depends on the machine, the clock or a
temporary path, so the same options give byte-identical files
(:attr:`Generated.sha256`).  :func:`write` puts them in a directory without
overwriting unless asked.

Files:

``dsc_controller.c/.h``
    ``dsc_controller_step`` (one sample period), ``dsc_controller_rhs``
    (continuous time) and ``dsc_controller_info`` (what the file was built
    with).
``plant_rhs.c/.h`` (``with_plant``)
    ``plant_rhs``: the robot and motors (6)-(8).
``dsc_reference.c/.h``, ``closed_loop.c`` (``harness``)
    The reference robot (9) with the scenario's schedule, and a ``main``
    that runs the scenario without disturbance and writes a CSV.
``Makefile``, ``CMakeLists.txt``
    Static library ``libdsc.a``, shared ``libdsc.so`` (for
    ``dsclab simulate --controller-lib``) and the harness; C99 and libm only.

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> g = render(Scenario.paper(), harness=True)
>>> sorted(g.files)[:4]
['CMakeLists.txt', 'Makefile', 'closed_loop.c', 'dsc_controller.c']
>>> g.sha256 == render(Scenario.paper(), harness=True).sha256
True
"""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import casadi as ca

from .errors import ScenarioError
from .discrete import (DISCRETIZATIONS, controller_info_function, controller_rhs_function,
                       controller_step_function)
from .functions import plant_function, reference_function
from .initial import initial_state
from .params import Gains, PhysicalParams
from .scenario import Scenario

__all__ = ["render", "write", "Generated", "operation_count", "FileExistsInOutput",
           "GAINS_MODES", "REALS"]

GAINS_MODES = ("baked", "runtime")
REALS = ("double", "float")

_INPUT_DOCS = {
    "x1": "[3] posture q = (x [m], y [m], theta [rad])",
    "x2": "[2] wheel angular velocities (v1, v2) [rad/s]",
    "x3": "[2] armature currents (ia1, ia2) [A]",
    "ref": "[6] reference sample (x_r [m], y_r [m], theta_r [rad], v_r [m/s], "
           "omega_r [rad/s], vdot_r [m/s^2])",
    "xc": "[8] controller state (x2f1, x2f2 [rad/s], x3f1, x3f2 [A], ahat1..ahat4 [-]): "
          "filters (16), (23) and estimates (15), (22), (27)",
    "gains": "[17] gains, in this order: " + ", ".join(Gains.names()) + " (tau2, tau3 in s)",
    "h": "[1] sample period [s]",
    "u": "[2] armature voltages (u1, u2) [V], (26)",
    "xc_next": "[8] controller state at t + h",
    "xc_dot": "[8] time derivative of xc",
    "S1": "[3] tracking errors (S11 [m], S12 [m], Sbar13 [rad]), (10); optional",
    "S13": "[1] S13 of (12) [rad]; optional",
    "S2": "[2] S2 of (17) [rad/s]; optional",
    "S3": "[2] S3 of (24) [A]; optional",
    "xbar2": "[2] virtual control (14) [rad/s]; optional",
    "xbar3": "[2] virtual control (21) [A]; optional",
    "x1dot": "[3] dq/dt [m/s, m/s, rad/s], (6)",
    "x2dot": "[2] dv/dt [rad/s^2], (7)",
    "x3dot": "[2] dia/dt [A/s], (8)",
    "tau_d": "[2] disturbance torques [N m] (Assumption 1)",
    "phys": "[22] physical parameters, in this order: " + ", ".join(PhysicalParams.names())
            + " (SI units)",
    "t": "[1] time [s]",
    "xr": "[3] reference posture (x_r [m], y_r [m], theta_r [rad])",
    "zr": "[3] (v_r [m/s], omega_r [rad/s], vdot_r [m/s^2]) of the schedule at t",
    "xr_dot": "[3] d(x_r, y_r, theta_r)/dt, (9)",
    "discretization": "[1] 1 = euler, 2 = rk4",
}


class FileExistsInOutput(FileExistsError):
    """A file :func:`write` would create exists already (pass ``force=True``)."""


@dataclass(frozen=True)
class Generated:
    """Generated files and what they contain.

    Attributes
    ----------
    files : dict
        File name → text, in writing order.
    options : dict
        The options they were generated with.
    stats : dict
        ``n_instructions`` and ``flops`` (see :func:`operation_count`) of the
        controller step and rhs.
    """

    files: dict
    options: dict
    stats: dict = field(default_factory=dict)

    @property
    def manifest(self) -> str:
        """``sha256sum`` lines of every file (check with ``sha256sum -c MANIFEST.sha256``)."""
        return "".join(f"{hashlib.sha256(t.encode()).hexdigest()}  {n}\n"
                       for n, t in sorted(self.files.items()))

    @property
    def sha256(self) -> str:
        """One hash of all files (the hash of :attr:`manifest`)."""
        return hashlib.sha256(self.manifest.encode()).hexdigest()

    def lines(self) -> dict:
        """Lines per C file."""
        return {n: t.count("\n") for n, t in self.files.items() if n.endswith((".c", ".h"))}


def operation_count(fn: ca.Function) -> dict:
    """Floating-point operations of one call of an SX Function.

    Returns ``{"n_instructions", "flops", "transcendental"}``: every
    instruction that is not an input, output, constant or assignment counts
    as one flop; ``transcendental`` counts sin, cos, tan, atan, atan2, exp,
    log, sqrt, pow among them.

    Examples
    --------
    >>> import casadi as ca
    >>> x = ca.SX.sym('x')
    >>> operation_count(ca.Function('f', [x], [ca.sin(x) * x + 1]))['flops']
    3
    """
    skip = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST, ca.OP_ASSIGN, ca.OP_PARAMETER}
    trans = {ca.OP_SIN, ca.OP_COS, ca.OP_TAN, ca.OP_ATAN, ca.OP_ATAN2, ca.OP_EXP,
             ca.OP_LOG, ca.OP_SQRT, ca.OP_POW, ca.OP_CONSTPOW}
    n = fn.n_instructions()
    ops = [fn.instruction_id(k) for k in range(n)]
    return {"n_instructions": n, "flops": sum(op not in skip for op in ops),
            "transcendental": sum(op in trans for op in ops)}


_FUNC_DEF = re.compile(r"^((?:static |CASADI_SYMBOL_EXPORT )[^\n;]*?\b\w+)\(([^()]*)\)\s*\{",
                       re.MULTILINE)


def _silence_unused(source: str) -> str:
    """Add ``(void)param;`` to every generated function, for ``-Wextra -Werror``."""
    def fix(m: re.Match) -> str:
        params = [p.strip() for p in m.group(2).split(",")]
        names = [re.findall(r"(\w+)\s*$", p)[0] for p in params if p and p != "void"]
        voids = "".join(f" (void){n};" for n in names)
        return f"{m.group(0)}{voids}"
    return _FUNC_DEF.sub(fix, source)


def _casadi_c(name: str, functions, real: str) -> tuple[str, str]:
    """C source and header of ``functions`` in one file ``name.c``."""
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": True, "casadi_real": real,
                                             "verbose": False})
        for f in functions:
            gen.add(f)
        gen.generate(tmp + os.sep)
        src = Path(tmp, f"{name}.c").read_text()
        hdr = Path(tmp, f"{name}.h").read_text()
    return _silence_unused(src), hdr


def _doc_io(fn: ca.Function, indent: str = " *   ") -> str:
    lines = [f"{indent}inputs (arg[i]):"]
    for i, n in enumerate(fn.name_in()):
        lines.append(f"{indent}  {i}: {n:8s} {_INPUT_DOCS.get(n, '')}")
    lines.append(f"{indent}outputs (res[i]; a NULL pointer skips that output):")
    for i, n in enumerate(fn.name_out()):
        lines.append(f"{indent}  {i}: {n:8s} {_INPUT_DOCS.get(n, '')}")
    return "\n".join(lines)


def _banner(scenario: Scenario, options: dict) -> str:
    version = metadata.version("dsclab")
    opts = ", ".join(f"{k}={v}" for k, v in options.items())
    return (f"/* Generated by dsclab {version} with CasADi {ca.__version__} from scenario "
            f"'{scenario.name}' ({opts}).\n"
            " * Park, Yoo, Park & Choi (2010), adaptive dynamic-surface control of an electrically\n"
            " * driven nonholonomic mobile robot. Regenerate with dsclab codegen; do not edit.\n */\n")


def _header(name: str, banner: str, doc: str, casadi_header: str) -> str:
    guard = f"{name.upper()}_H"
    body = casadi_header.split("*/", 1)[1].lstrip("\n")  # drop CasADi's own banner
    return (f"{banner}#ifndef {guard}\n#define {guard}\n\n/*\n{doc}\n */\n\n{body}"
            f"\n#endif /* {guard} */\n")


def _c_array(values) -> str:
    return "{" + ", ".join(repr(float(v)) for v in values) + "}"


def _controller_doc(step, rhs, opts: dict, scenario: Scenario, stats: dict) -> str:
    gains = opts["gains"]
    lines = [
        " * DSC controller of Section III-A: laws (10)-(27) translated from dsclab.symbolic.",
        f" * Real type: casadi_real = {opts['real']}; integers: casadi_int.",
        " *",
        " * Calling convention (CasADi): f(arg, res, iw, w, mem) with arrays of pointers,",
        " * no heap allocation. Work sizes: <f>_SZ_ARG, <f>_SZ_RES, <f>_SZ_IW, <f>_SZ_W",
        " * (also from <f>_work()); this code needs no iw/w (sizes 0) and keeps every",
        " * intermediate in local variables (stack).",
        " *",
        " * dsc_controller_step: one sample period h; discretization of the controller state",
        f" *   = {opts['discretization']} "
        + ("(xc_next = xc + h f(xc))" if opts["discretization"] == "euler" else
           "(classical Runge-Kutta 4 on dxc/dt = f(xc))")
        + " with the measurement and reference held over h;",
        " *   u is the control at the start of the step (apply it for the whole period).",
    ]
    if gains == "baked":
        lines.append(f" *   Gains and h = {scenario.simulation.dt!r} s are compiled in "
                     f"(scenario '{scenario.name}'):")
        for n, v in zip(Gains.names(), scenario.gains.vector()):
            lines.append(f" *     {n} = {float(v)!r}")
    else:
        lines.append(" *   Gains and h are runtime inputs.")
    lines += [_doc_io(step), " *",
              f" *   {stats['step']['flops']} floating-point operations per call "
              f"({stats['step']['transcendental']} of them sin/cos/atan/sqrt/pow).",
              " *",
              " * dsc_controller_rhs: continuous-time controller, for your own integrator.",
              _doc_io(rhs), " *",
              " * dsc_controller_info: no inputs; outputs gains[17] and h (NaN when runtime)",
              " *   and the discretization code (1 = euler, 2 = rk4).",
              " *",
              " * Example (baked gains):",
              " *   const casadi_real *arg[dsc_controller_step_SZ_ARG] = {x1, x2, x3, ref, xc};",
              " *   casadi_real *res[dsc_controller_step_SZ_RES] = {u, xc_next};  (rest NULL)",
              " *   casadi_int iw[dsc_controller_step_SZ_IW + 1];",
              " *   casadi_real w[dsc_controller_step_SZ_W + 1];",
              " *   if (dsc_controller_step(arg, res, iw, w, 0)) { error }"]
    return "\n".join(lines)


def _simple_doc(title: str, fn) -> str:
    return "\n".join([f" * {title}", " * Calling convention as in dsc_controller.h (CasADi, "
                      "no heap).", _doc_io(fn)])


_TEMPLATES = Path(__file__).with_name("ctemplates")


def _template(name: str, **subs) -> str:
    text = (_TEMPLATES / name).read_text(encoding="utf-8")
    for k, v in subs.items():
        text = text.replace("@" + k + "@", str(v))
    left = re.findall(r"@[A-Z_]+@", text)
    if left:
        raise RuntimeError(f"template {name}: unfilled {left}")
    return text


def render(scenario: Scenario, *, gains: str = "baked", real: str = "double",
           discretization: str = "rk4", with_plant: bool = False,
           harness: bool = False) -> Generated:
    """Generate the C files for ``scenario`` (in memory).

    Parameters
    ----------
    scenario
        Gains, sample period (``simulation.dt``), physical parameters and
        reference schedule for baked constants and the harness.
    gains
        ``"baked"`` (compiled-in constants) or ``"runtime"`` (inputs).
    real
        ``"double"`` or ``"float"`` (single precision for microcontrollers).
    discretization
        ``"euler"`` or ``"rk4"`` for the controller state over one period.
    with_plant
        Also ``plant_rhs.c/.h``.
    harness
        Also ``dsc_reference.c/.h`` and ``closed_loop.c`` (implies ``with_plant``).

    Returns
    -------
    Generated
    """
    if gains not in GAINS_MODES:
        raise ValueError(f"gains: expected one of {', '.join(GAINS_MODES)}, got {gains!r}")
    if real not in REALS:
        raise ValueError(f"real: expected one of {', '.join(REALS)}, got {real!r}")
    if discretization not in DISCRETIZATIONS:
        raise ValueError(f"discretization: expected one of {', '.join(DISCRETIZATIONS)}, "
                         f"got {discretization!r}")
    with_plant = with_plant or harness
    opts = {"gains": gains, "real": real, "discretization": discretization,
            "with_plant": with_plant, "harness": harness}
    banner = _banner(scenario, opts)
    g = scenario.gains.vector() if gains == "baked" else None
    h = scenario.simulation.dt if gains == "baked" else None
    if scenario.controller.kind != "dsc":
        raise ScenarioError("controller.kind", '"dsc" (codegen writes the DSC controller)',
                            scenario.controller.kind)
    options = scenario.controller
    step = controller_step_function(discretization=discretization, gains=g, h=h, options=options)
    rhs = controller_rhs_function(gains=g, options=options)
    info = controller_info_function(discretization=discretization, gains=g, h=h)
    stats = {"step": operation_count(step), "rhs": operation_count(rhs)}
    files: dict = {}
    src, hdr = _casadi_c("dsc_controller", [step, rhs, info], real)
    files["dsc_controller.h"] = _header("dsc_controller", banner,
                                        _controller_doc(step, rhs, opts, scenario, stats), hdr)
    files["dsc_controller.c"] = banner + src
    sources = ["dsc_controller.c"]
    if with_plant:
        plant = plant_function()
        args = plant.sx_in()
        plant = ca.Function("plant_rhs", args, plant(*args), plant.name_in(),
                            plant.name_out(), {"cse": True})
        stats["plant"] = operation_count(plant)
        src, hdr = _casadi_c("plant_rhs", [plant], real)
        files["plant_rhs.h"] = _header("plant_rhs", banner, _simple_doc(
            "plant_rhs: robot kinematics (6), dynamics (7) and DC motors (8).", plant), hdr)
        files["plant_rhs.c"] = banner + src
        sources.append("plant_rhs.c")
    if harness:
        ref = reference_function(scenario.reference)
        args = ref.sx_in()
        ref = ca.Function("dsc_reference", args, ref(*args), ref.name_in(), ref.name_out(),
                          {"cse": True})
        src, hdr = _casadi_c("dsc_reference", [ref], real)
        files["dsc_reference.h"] = _header("dsc_reference", banner, _simple_doc(
            f"dsc_reference: reference robot (9) driven by the schedule of scenario "
            f"'{scenario.name}'.", ref), hdr)
        files["dsc_reference.c"] = banner + src
        sources.append("dsc_reference.c")
        files["closed_loop.c"] = banner + _harness(scenario, gains, real)
    files["Makefile"] = _template("Makefile.in", SOURCES=" ".join(sources),
                                  RUN="closed_loop.csv" if harness else "",
                                  HARNESS="closed_loop" if harness else "")
    files["CMakeLists.txt"] = _template(
        "CMakeLists.txt.in", SOURCES=" ".join(sources),
        HARNESS=("add_executable(closed_loop closed_loop.c)\n"
                 "target_link_libraries(closed_loop PRIVATE dsc)\n") if harness else "")
    return Generated(files, opts, stats)


def _harness(scenario: Scenario, gains: str, real: str) -> str:
    X0 = initial_state(scenario)  # the simulator's X(0)
    z0, xc0 = X0[:10], X0[10:]
    if gains == "runtime":
        gain_decl = f"static const casadi_real GAINS[17] = {_c_array(scenario.gains.vector())};\n"
        step_args = "x1, x2, x3, ref, xc, GAINS, &H"
    else:
        gain_decl = ""
        step_args = "x1, x2, x3, ref, xc"
    return _template(
        "closed_loop.c.in", N_STEPS=scenario.simulation.n_steps,
        H=repr(float(scenario.simulation.dt)),
        PHYS=_c_array(scenario.physical.vector()), GAIN_DECL=gain_decl,
        Z0=_c_array(z0), XC0=_c_array(xc0), STEP_ARGS=step_args,
        FMT="%.17g" if real == "double" else "%.9g", SCENARIO=scenario.name)


def write(generated: Generated, out: str | Path, *, force: bool = False) -> dict:
    """Write ``generated`` (plus ``MANIFEST.sha256``) into ``out``; returns name → Path.

    ``out`` is created if missing.  Raises :class:`FileExistsInOutput` when a
    file exists already and ``force`` is false (nothing is written then).
    """
    out = Path(out)
    files = {**generated.files, "MANIFEST.sha256": generated.manifest}
    if not force:
        for name in files:
            if (out / name).exists():
                raise FileExistsInOutput(f"{out / name} exists (use --force to overwrite)")
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, text in files.items():
        p = out / name
        p.write_text(text, encoding="utf-8", newline="\n")
        paths[name] = p
    return paths
