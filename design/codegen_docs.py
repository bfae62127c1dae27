"""Documentation text and harness of the generated C directory (:mod:`~dsclab.design.codegen`).

Header documentation (``dsc_controller_doc.in``), the directory's ``README.md``
and ``closed_loop.c`` are filled in from the templates in ``ctemplates/``, in one
pass, so a value (user text) is never searched for a placeholder.  The harness
starts from the xc(0) ``dsc_controller_init`` returns, with x2f(0), x3f(0)
replaced by the simulator's when the scenario sets ``initial.x2f`` or
``initial.x3f``; z(0), ia(0) and â(0) always come from the scenario.

Examples
--------
>>> import dataclasses
>>> from dsclab.design.scenario import Scenario
>>> s = Scenario.paper()
>>> "XF0" in _harness(s, "baked", "double")
False
>>> s = s.replace(initial=dataclasses.replace(s.initial, x3f=(0.0, 0.0)))
>>> _given_filters(s), "xc[i] = XF0[i]" in _harness(s, "baked", "double")
(['x3f'], True)
"""

from __future__ import annotations

import re
import textwrap
from importlib import metadata
from pathlib import Path

import casadi as ca

from .initial import initial_state
from .params import Gains, PhysicalParams
from .scenario import Scenario
from .usertext import c_comment, md_text

__all__ = ["INTS"]

#: ``--int`` → the C type of ``casadi_int`` (int64 is CasADi's own type, which
#: ``casadi.external`` and ``dsclab simulate --controller-lib`` need).
INTS = {"int64": "long long int", "int32": "int32_t"}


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
    "ahat0": "[4] initial estimates ahat(0) (ahat1..ahat4 [-])",
    "xc0": "[8] controller state xc(0) = (xbar2(0) of (16), xbar3(0) of (23), ahat0)",
}


def _doc_io(fn: ca.Function, indent: str = " *   ") -> str:
    lines = [f"{indent}inputs (arg[i]):"]
    for i, n in enumerate(fn.name_in()):
        lines.append(f"{indent}  {i}: {n:8s} {_INPUT_DOCS.get(n, '')}")
    lines.append(f"{indent}outputs (res[i]; a NULL pointer skips that output):")
    for i, n in enumerate(fn.name_out()):
        lines.append(f"{indent}  {i}: {n:8s} {_INPUT_DOCS.get(n, '')}")
    return "\n".join(lines)


def _c_array(values, *, cast: bool = False) -> str:
    """A C initializer; ``cast`` writes ``(casadi_real)v`` (float code, same rounding as before)."""
    pre = "(casadi_real)" if cast else ""
    return "{" + ", ".join(pre + repr(float(v)) for v in values) + "}"


def _contract(opts: dict, stats: dict) -> dict:
    """Aliasing, return-code and thread-safety sentences for the header and the README."""
    types = f"casadi_real is {opts['real']}, casadi_int is {INTS[opts['int']]}"
    if stats["in_place"]:
        alias = ("dsc_controller_step may update the state in place: res[1] == arg[4] "
                 "(xc_next == xc) is allowed; no entry of xc is read after the same entry of "
                 "xc_next is written (checked when generated, tested in C). No other output may overlap an "
                 "input or another output; dsc_controller_init's xc0 must not overlap its inputs.")
    else:
        alias = ("In-place update is NOT allowed: res[1] (xc_next) must not overlap arg[4] (xc), "
                 "because the step reads entries of xc after it wrote them in xc_next; "
                 "use a second array and copy. No output may overlap an input or another output.")
    if stats["returns_zero"]:
        ret = ("Every function returns 0: this code has no failure path (no solver, no "
               "allocation, no check). In CasADi's convention nonzero means failure with the "
               "outputs undefined, so test the value anyway. Non-finite inputs are not detected: "
               "they give non-finite outputs and 0.")
    else:
        ret = "0 on success; nonzero means failure and the outputs are then undefined."
    threads = ("No static or global mutable data (file-scope data are static const sparsity "
               "patterns and string literals), no heap, no I/O; mem is ignored (pass 0) and the "
               "checkout, release, incref and decref functions do nothing. Every function is "
               "re-entrant and "
               "may run concurrently in threads or interrupt handlers as long as each call has "
               "its own arg/res pointer arrays, outputs and iw/w. libm (sin, cos, atan, sqrt) may "
               "set errno.")
    return {"types": types, "alias": alias, "returns": ret, "threads": threads}


def _wrap(text: str, prefix: str, width: int = 92, *, hang: str | None = None) -> list[str]:
    return textwrap.wrap(text, width, initial_indent=prefix,
                         subsequent_indent=prefix + "  " if hang is None else hang,
                         break_on_hyphens=False, break_long_words=False)


def _md(label: str, text: str) -> str:
    """A wrapped Markdown bullet."""
    return "\n".join(_wrap(f"**{label}.** {text}", "- ", 94, hang="  "))


def _controller_doc(fns: dict, opts: dict, scenario: Scenario, stats: dict) -> str:
    c = _contract(opts, stats)
    if opts["gains"] == "baked":
        step_gains = [f" *   Gains and h = {scenario.simulation.dt!r} s are compiled in "
                      f"(scenario '{c_comment(scenario.name)}'):"]
        step_gains += [f" *     {n} = {float(v)!r}"
                       for n, v in zip(Gains.names(), scenario.gains.vector())]
    else:
        step_gains = [" *   Gains and h are runtime inputs."]
    return _template(
        "dsc_controller_doc.in", TYPES=c["types"],
        INIT_GAINS=("Gains compiled in (as for the step)." if opts["gains"] == "baked" else
                    "Gains are an input (as for the step)."),
        INIT_IO=_doc_io(fns["init"]), STEP_IO=_doc_io(fns["step"]), RHS_IO=_doc_io(fns["rhs"]),
        DISCRETIZATION=opts["discretization"] + (
            " (xc_next = xc + h f(xc))" if opts["discretization"] == "euler" else
            " (classical Runge-Kutta 4 on dxc/dt = f(xc))"),
        STEP_GAINS="\n".join(step_gains), FLOPS=stats["step"]["flops"],
        LIMITS="\n".join(_limits_doc(scenario)),
        TRANSCENDENTAL=stats["step"]["transcendental"],
        ALIAS="\n".join(_wrap("Aliasing: " + c["alias"], " * ")),
        RETURNS="\n".join(_wrap("Return codes: " + c["returns"], " * ")),
        THREADS="\n".join(_wrap("Threads, interrupts, re-entrancy: " + c["threads"], " * ")),
        XC_OUT="xc" if stats["in_place"] else "xc_next").rstrip("\n")


def _limits_doc(scenario: Scenario, prefix: str = " * ") -> list[str]:
    """What the generated step does with the scenario's actuator limits (header and README)."""
    lim = scenario.actuator
    if lim.u_max is None:
        text = ["Actuator limits: none in this scenario; u is the unclamped voltage of (26) "
                "(set [actuator] u_max in the scenario for a clamp in this code)."]
    else:
        u1, u2 = (repr(float(v)) for v in lim.u_max)
        text = [f"Actuator limits (compiled in): u_i = min(max(u_i of (26), -u_max,i), u_max,i) "
                f"with u_max = ({u1}, {u2}) V, in dsc_controller_step and dsc_controller_rhs "
                "(the applied voltage is the output u; the simulator clamps the same way)."]
        if lim.freeze_adaptation:
            text.append("Anti-windup (freeze_adaptation): dahat/dt = 0, in every stage of the "
                        "step, while |u_i of (26)| > u_max,i for either wheel: the estimates "
                        "ahat1..ahat4 in xc are held while the voltage is clamped.")
        else:
            text.append("The adaptation laws (15), (22), (27) keep integrating while the voltage "
                        "is clamped (no anti-windup; [actuator] freeze_adaptation = true adds it).")
    if lim.i_max is not None:
        i1, i2 = (repr(float(v)) for v in lim.i_max)
        text.append(f"Current limit i_max = ({i1}, {i2}) A: a property of the drive, NOT done by "
                    "this controller (the drive holds |ia_i| at i_max,i when the voltage would "
                    "push it further; plant_rhs models that drive).")
    text.append("Theorem 1 of the paper assumes an unconstrained actuator." if lim.active else "")
    return [line for t in text if t for line in _wrap(t, prefix)]


def _simple_doc(title: str, fn) -> str:
    return "\n".join([f" * {title}", " * Calling convention as in dsc_controller.h (CasADi, "
                      "no heap, returns 0, no mutable static data: re-entrant).",
                      " * Outputs must not overlap inputs.", _doc_io(fn)])


_TEMPLATES = Path(__file__).with_name("ctemplates")


def _template(name: str, **subs) -> str:
    text = (_TEMPLATES / name).read_text(encoding="utf-8")
    left = sorted(set(re.findall(r"@([A-Z_0-9]+)@", text)) - set(subs))
    if left:
        raise RuntimeError(f"template {name}: unfilled {left}")
    # One pass over the template: a value (user text) is never searched for @KEY@.
    return re.sub(r"@([A-Z_0-9]+)@", lambda m: str(subs[m.group(1)]), text)


_FILE_DOCS = {
    "dsc_controller.h": "the API: every input and output with units, aliasing, return codes",
    "dsc_controller.c": "`dsc_controller_init`, `dsc_controller_step`, `dsc_controller_rhs`, "
                        "`dsc_controller_info`",
    "plant_rhs.h": "`plant_rhs`: the robot and motors (6)-(8)",
    "plant_rhs.c": "its code",
    "dsc_reference.h": "`dsc_reference`: the reference robot (9) with the scenario's schedule",
    "dsc_reference.c": "its code",
    "closed_loop.c": "the scenario in C without disturbance, writing `closed_loop.csv`",
    "dsc_controller_step.casadi": "`casadi.Function.save` of the step",
    "dsc_controller_init.casadi": "`casadi.Function.save` of the initial state",
    "plant_rhs.casadi": "`casadi.Function.save` of the plant",
    "Makefile": "`make`: `libdsc.a`, `libdsc.so` (and runs the harness)",
    "CMakeLists.txt": "`cmake -S . -B build && cmake --build build`",
    "MANIFEST.sha256": "`sha256sum -c MANIFEST.sha256` checks every file",
}


def _readme(scenario: Scenario, opts: dict, stats: dict, names: list) -> str:
    baked, flt = opts["gains"] == "baked", opts["real"] == "float"
    lit = (lambda v: f"{float(v)!r}f") if flt else (lambda v: repr(float(v)))
    dt = scenario.simulation.dt
    gains = "" if baked else "\n".join([
        *_wrap("const casadi_real gains[17] = {" + ", ".join(lit(v) for v in
                                                            scenario.gains.vector()) + "};",
               "  ", 92, hang="      "),
        f"  const casadi_real h = {lit(dt)}; /* s: call dsc_controller_step every h */", ""])
    inplace = stats["in_place"]
    c = _contract(opts, stats)
    casadi = [n for n in names if n.endswith(".casadi")]
    if casadi:
        cas = ("`" + "`, `".join(casadi) + "` hold the CasADi Functions the C code is generated "
               f"from (written by `casadi.Function.save`, CasADi {ca.__version__}). Load them "
               "without dsclab:\n\n```python\nimport casadi\nstep = casadi.Function.load("
               "\"dsc_controller_step.casadi\")\nprint(step)   # inputs and outputs as in "
               "dsc_controller.h\n```\n")
    else:
        cas = "Not written; `dsclab codegen --casadi` adds them.\n"
    files = "\n".join(f"| `{n}` | {_FILE_DOCS.get(n, '')} |" for n in [*names, "MANIFEST.sha256"]
                      if n != "README.md")
    o = ", ".join(f"{k}={v}" for k, v in opts.items())
    given = _given_filters(scenario)
    xf = "" if not given else "\n" + "\n".join(_wrap(
        "This scenario sets `initial." + "`, `initial.".join(given) + "`: `dsclab simulate` "
        "starts from xc[0..3] = {" + ", ".join(lit(v) for v in initial_state(scenario)[10:14])
        + "}; set them after the call to start there (`closed_loop.c` does).", "  ", 92, hang="  "))
    return _template(
        "README.md.in", SCENARIO=md_text(scenario.name),
        GENERATED=f"Generated by dsclab {metadata.version('dsclab')} with CasADi "
                  f"{ca.__version__} ({o}).",
        FILES=files, H=repr(float(dt)), AHAT0="{" + ", ".join(lit(v) for v in
                                                           scenario.initial.ahat) + "}",
        GAINS=gains, XF_README=xf,
        INIT_ARGS="x1, x2, x3, ref, ahat0" + ("" if baked else ", gains"),
        STEP_ARGS="x1, x2, x3, ref, xc" + ("" if baked else ", gains, &h"),
        STEP_RES="u, xc" if inplace else "u, xc_next",
        RES_NOTE="xc in place; NULL outputs are skipped" if inplace else
                 "NULL outputs are skipped",
        XC_NEXT="" if inplace else ", xc_next[8]",
        COPY="" if inplace else "    memcpy(xc, xc_next, sizeof xc);\n",
        STRING_H="" if inplace else "#include <string.h>\n",
        ALIAS=_md("Aliasing", c["alias"]), RETURNS=_md("Return codes", c["returns"]),
        THREADS=_md("Threads, interrupts, re-entrancy", c["threads"]),
        TYPES=_md("Types", f"`casadi_real` is `{opts['real']}` and `casadi_int` is "
                  f"`{INTS[opts['int']]}` (`dsclab codegen --real`, `--int`); do not define "
                  "`casadi_real` or `casadi_int` yourself before including the header. "
                  "`dsclab simulate --controller-lib libdsc.so` (through `casadi.external`) "
                  "needs `--real double --int int64`, CasADi's own types."),
        LIMITS=_md("Limits", " ".join(
            line.strip() for line in _limits_doc(scenario, prefix=""))),
        CASADI=cas)


def _given_filters(scenario: Scenario) -> list[str]:
    """The filter states the scenario sets (``initial.x2f``, ``initial.x3f``)."""
    return [n for n in ("x2f", "x3f") if getattr(scenario.initial, n) is not None]


def _harness(scenario: Scenario, gains: str, real: str) -> str:
    X0 = initial_state(scenario)  # the simulator's X(0); xc(0) comes from dsc_controller_init
    cast = real == "float"
    given = _given_filters(scenario)
    if given:  # the filter states the scenario sets (and x3f(0), which follows x2f(0)): as simulate
        xf_decl = f"static const casadi_real XF0[4] = {_c_array(X0[10:14], cast=cast)};\n"
        xf_set = ("      for (i = 0; i < 4; ++i) xc[i] = XF0[i]; "
                  f"/* x2f(0), x3f(0): the scenario sets initial.{', initial.'.join(given)} */\n")
        xf_note = (" *\n * The scenario sets initial." + ", initial.".join(given) + ": after "
                   "dsc_controller_init, x2f(0), x3f(0)\n * (xc[0..3]) are set to XF0, the "
                   "values `dsclab simulate` starts from.\n")
    else:
        xf_decl = xf_set = xf_note = ""
    if gains == "runtime":
        gain_decl = ("static const casadi_real GAINS[17] = "
                     f"{_c_array(scenario.gains.vector(), cast=cast)};\n")
        step_args, init_args = "x1, x2, x3, ref, xc, GAINS, &H", "x1, x2, x3, ref, AHAT0, GAINS"
    else:
        gain_decl = ""
        step_args, init_args = "x1, x2, x3, ref, xc", "x1, x2, x3, ref, AHAT0"
    return _template(
        "closed_loop.c.in", N_STEPS=scenario.simulation.n_steps,
        H=("(casadi_real)" if cast else "") + repr(float(scenario.simulation.dt)),
        PHYS=_c_array(scenario.physical.vector(), cast=cast), GAIN_DECL=gain_decl,
        Z0=_c_array(X0[:10], cast=cast), AHAT0=_c_array(scenario.initial.ahat, cast=cast),
        STEP_ARGS=step_args, INIT_ARGS=init_args, XF_DECL=xf_decl, XF_SET=xf_set, XF_NOTE=xf_note,
        FMT="%.17g" if real == "double" else "%.9g", SCENARIO=c_comment(scenario.name))
