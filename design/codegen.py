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
    ``dsc_controller_init`` (the controller state xc(0) of (16), (23)),
    (with the scenario's ``[actuator] u_max``, the step and rhs clamp u to it
    and, with ``freeze_adaptation``, hold â while clamped; the header says so
    with the values; a current limit ``i_max`` is the drive's, modelled in
    ``plant_rhs`` and not in the controller),
    ``dsc_controller_step`` (one sample period), ``dsc_controller_rhs``
    (continuous time) and ``dsc_controller_info`` (what the file was built
    with).  The header states the aliasing rule (checked here by
    :func:`in_place_safe`), the return codes and thread safety (checked by
    :func:`static_mutable_data` and :func:`returns_only_zero`).
``plant_rhs.c/.h`` (``with_plant``)
    ``plant_rhs``: the robot and motors (6)-(8).
``dsc_reference.c/.h``, ``closed_loop.c`` (``harness``)
    The reference robot (9) with the scenario's schedule, and a ``main``
    that runs the scenario without disturbance and writes a CSV.
``*.casadi`` (``casadi_files``)
    ``dsc_controller_step``, ``dsc_controller_init`` (and ``plant_rhs``)
    written by ``casadi.Function.save``, for ``casadi.Function.load``
    without dsclab.
``README.md``
    How to use the files, with a complete C example.
``Makefile``, ``CMakeLists.txt``
    Static library ``libdsc.a``, shared ``libdsc.so`` (for
    ``dsclab simulate --controller-lib``) and the harness; C99 and libm only.

Every ``.c`` includes its own header; the sources compile without a
warning under ``-Wall -Wextra -pedantic -Wmissing-prototypes
-Wstrict-prototypes -Wshadow -Wconversion`` (see
:mod:`dsclab.verify.sim.cbuild`).

Examples
--------
>>> from dsclab.design.scenario import Scenario
>>> g = render(Scenario.paper(), harness=True)
>>> sorted(g.files)[:4]
['CMakeLists.txt', 'Makefile', 'README.md', 'closed_loop.c']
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

from .codegen_docs import INTS, _controller_doc, _harness, _readme, _simple_doc, _template
from .discrete import (DISCRETIZATIONS, controller_info_function, controller_init_function,
                       controller_rhs_function, controller_step_function)
from .errors import ScenarioError
from .functions import plant_function, reference_function
from .scenario import Scenario
from .usertext import c_comment

__all__ = ["render", "write", "Generated", "operation_count", "FileExistsInOutput",
           "GeneratedCodeError", "in_place_safe", "static_mutable_data", "returns_only_zero",
           "GAINS_MODES", "REALS", "INTS", "ABI_EXTERNAL"]

GAINS_MODES = ("baked", "runtime")
REALS = ("double", "float")


class FileExistsInOutput(FileExistsError):
    """A file :func:`write` would create exists already (pass ``force=True``)."""


class GeneratedCodeError(RuntimeError):
    """CasADi's C output is not in the form the headers document (a CasADi change)."""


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


def in_place_safe(fn: ca.Function, input: str, output: str) -> bool:
    """Whether generated C of SX ``fn`` may get the same array for ``input`` and ``output``.

    CasADi's C code runs the instructions of an SX Function in order, reading
    an input entry where the algorithm reads it and writing an output entry
    where it is ready.  With ``res[j] == arg[i]`` (dense, same length), entry
    ``n`` is one memory cell: the call may update in place exactly when no
    instruction reads input entry ``n`` after output entry ``n`` is written.

    Examples
    --------
    >>> import casadi as ca
    >>> x = ca.SX.sym('x', 2)
    >>> in_place_safe(ca.Function('f', [x], [2 * x], ['x'], ['y']), 'x', 'y')
    True
    >>> in_place_safe(ca.Function('swap', [x], [x[::-1]], ['x'], ['y']), 'x', 'y')
    False
    """
    i, j = fn.index_in(input), fn.index_out(output)
    n = fn.nnz_in(i)
    if not (fn.sparsity_in(i).is_dense() and fn.sparsity_out(j).is_dense()
            and fn.nnz_out(j) == n):
        return False
    last_read, first_write = [-1] * n, [None] * n
    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        if op == ca.OP_INPUT and fn.instruction_input(k)[0] == i:
            last_read[fn.instruction_input(k)[1]] = k
        elif op == ca.OP_OUTPUT and fn.instruction_output(k)[0] == j:
            e = fn.instruction_output(k)[1]
            first_write[e] = k if first_write[e] is None else first_write[e]
    return all(w is None or r < w for r, w in zip(last_read, first_write))


_STATIC_DATA = re.compile(r"^[ \t]*static[ \t]+(?!const\b)[^(\n]*[;=\[][^\n]*", re.MULTILINE)


def static_mutable_data(source: str) -> list[str]:
    """Declarations of ``static`` data that is not ``const`` in C ``source`` (file scope or local).

    Examples
    --------
    >>> static_mutable_data("static const int s[2] = {1, 2};\\nstatic double acc = 0;\\n")
    ['static double acc = 0;']
    >>> static_mutable_data("static int f(const double* x) { return 0; }")
    []
    """
    return [m.group(0).strip() for m in _STATIC_DATA.finditer(source)]


_BODY = re.compile(r"^static int (casadi_f\d+)\([^)]*\) \{(.*?)^\}", re.MULTILINE | re.DOTALL)


def returns_only_zero(source: str) -> bool:
    """Whether every generated function body (``casadi_f<n>``) in ``source`` only ``return 0;``.

    Examples
    --------
    >>> returns_only_zero("static int casadi_f0(int mem) {\\n  return 0;\\n}\\n")
    True
    >>> returns_only_zero("static int casadi_f0(int mem) {\\n  if (mem) return 1;\\n"
    ...                   "  return 0;\\n}\\n")
    False
    """
    bodies = _BODY.findall(source)
    return bool(bodies) and all(set(re.findall(r"\breturn\b([^;]*);", b)) == {" 0"}
                                for _, b in bodies)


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


# CasADi's helpers (casadi_sq, casadi_fabs, ...) have external linkage and no prototype.
_HELPER = re.compile(r"^(casadi_real|casadi_int|int|void) (casadi_\w+\()", re.MULTILINE)
_LIBM = (r"(?<![\w.])(?:sin|cos|tan|asin|acos|atan2?|sinh|cosh|tanh|asinh|acosh|atanh|exp|expm1|"
         r"log|log1p|log10|sqrt|cbrt|pow|fabs|floor|ceil|fmod|fmin|fmax|erf|hypot|copysign)\(")
_DOUBLE_VALUED = re.compile(rf"\d\.|{_LIBM}")
_ASSIGNMENT = re.compile(r"^([ \t]*(?:if \(res\[\d+\]!=0\) )?(?:a\d+|res\[\d+\]\[\d+\])=|"
                         r"[ \t]*return )(.+);$", re.MULTILINE)


def _float_casts(source: str) -> str:
    """``(casadi_real)(...)`` around every right-hand side that is double (literal, libm).

    The implicit double-to-float conversion made explicit: same values, and
    ``-Wconversion`` has nothing to say.
    """
    def fix(m: re.Match) -> str:
        rhs = m.group(2)
        return f"{m.group(1)}(casadi_real)({rhs});" if _DOUBLE_VALUED.search(rhs) else m.group(0)
    return _ASSIGNMENT.sub(fix, source)


def _casadi_c(name: str, functions, real: str, int_type: str) -> tuple[str, str]:
    """C source and header of ``functions`` in one file ``name.c``; the source includes the header."""
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": True, "casadi_real": real,
                                             "casadi_int": INTS[int_type], "verbose": False})
        for f in functions:
            gen.add(f)
        gen.generate(tmp + os.sep)
        src = Path(tmp, f"{name}.c").read_text()
        hdr = Path(tmp, f"{name}.h").read_text()
    cpp = "#ifdef __cplusplus"
    if cpp not in src or cpp not in hdr:
        raise GeneratedCodeError(f"{name}: no '{cpp}' block in CasADi's output")
    src = src.replace(cpp, f'#include "{name}.h"\n\n{cpp}', 1)
    if int_type == "int32":
        hdr = hdr.replace(cpp, f"#include <stdint.h>\n\n{cpp}", 1)
    src = _HELPER.sub(r"static \1 \2", src)
    if name == "dsc_controller":
        src, hdr = _with_abi(src, hdr)
    if real == "float":
        src = _float_casts(src)
    return _silence_unused(src), hdr


#: ``dsc_controller_abi()`` of a library that ``casadi.external`` (``--controller-lib``) can
#: call: 100 · sizeof(casadi_int) + sizeof(casadi_real) for int64 and double.
ABI_EXTERNAL = 100 * 8 + 8


def _with_abi(src: str, hdr: str) -> tuple[str, str]:
    """Add ``int dsc_controller_abi(void)``: the type sizes this library was built with.

    A loader checks it (through ctypes, whose ``int`` return is the same in every
    build) before reading sparsity patterns as ``casadi_int`` arrays.

    Examples
    --------
    >>> src = "/* code */" + chr(10) + "#ifdef __cplusplus" + chr(10) + "}"
    >>> s, h = _with_abi(src, "int dsc_controller_init(void);")
    >>> "int dsc_controller_abi(void);" in h, s.count("dsc_controller_abi(void)")
    (True, 1)
    """
    decl = ("/* 100 * sizeof(casadi_int) + sizeof(casadi_real) of this build (808: int64 and double,\n"
            "   what casadi.external and dsclab simulate --controller-lib need) */\n"
            "int dsc_controller_abi(void);\n")
    first = "int dsc_controller_init("
    if first not in hdr:
        raise GeneratedCodeError("dsc_controller: no dsc_controller_init declaration in the header")
    hdr = hdr.replace(first, decl + first, 1)
    body = ("CASADI_SYMBOL_EXPORT int dsc_controller_abi(void) {\n"
            "  return (int)(100u * sizeof(casadi_int) + sizeof(casadi_real));\n}\n\n")
    tail = "#ifdef __cplusplus\n}"
    i = src.rfind(tail)
    if i < 0:
        raise GeneratedCodeError("dsc_controller: no closing extern \"C\" block in CasADi's output")
    return src[:i] + body + src[i:], hdr


def _banner(scenario: Scenario, options: dict) -> str:
    version = metadata.version("dsclab")
    opts = ", ".join(f"{k}={v}" for k, v in options.items())
    return (f"/* Generated by dsclab {version} with CasADi {ca.__version__} from scenario "
            f"'{c_comment(scenario.name)}' ({opts}).\n"
            " * Park, Yoo, Park & Choi (2010), adaptive dynamic-surface control of an electrically\n"
            " * driven nonholonomic mobile robot. Regenerate with dsclab codegen; do not edit.\n */\n")


def _header(name: str, banner: str, doc: str, casadi_header: str) -> str:
    guard = f"{name.upper()}_H"
    body = casadi_header.split("*/", 1)[1].lstrip("\n")  # drop CasADi's own banner
    return (f"{banner}#ifndef {guard}\n#define {guard}\n\n/*\n{doc}\n */\n\n{body}"
            f"\n#endif /* {guard} */\n")


def _check_options(gains: str, real: str, discretization: str, int_type: str) -> None:
    for arg, value, allowed in (("gains", gains, GAINS_MODES), ("real", real, REALS),
                                ("discretization", discretization, tuple(DISCRETIZATIONS)),
                                ("int_type", int_type, tuple(INTS))):
        if value not in allowed:
            raise ValueError(f"{arg}: expected one of {', '.join(allowed)}, got {value!r}")


def render(scenario: Scenario, *, gains: str = "baked", real: str = "double",
           discretization: str = "rk4", int_type: str = "int64", with_plant: bool = False,
           harness: bool = False, casadi_files: bool = False) -> Generated:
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
    int_type
        ``"int64"`` or ``"int32"``: ``casadi_int`` (:data:`INTS`).
    with_plant
        Also ``plant_rhs.c/.h``.
    harness
        Also ``dsc_reference.c/.h`` and ``closed_loop.c`` (implies ``with_plant``).
    casadi_files
        Also ``dsc_controller_step.casadi``, ``dsc_controller_init.casadi``
        (and ``plant_rhs.casadi`` with the plant): ``casadi.Function.save``
        of the Functions the C code is generated from.

    Returns
    -------
    Generated
    """
    _check_options(gains, real, discretization, int_type)
    with_plant = with_plant or harness
    opts = {"gains": gains, "real": real, "discretization": discretization, "int": int_type,
            "with_plant": with_plant, "harness": harness}
    banner = _banner(scenario, opts)
    g = scenario.gains.vector() if gains == "baked" else None
    h = scenario.simulation.dt if gains == "baked" else None
    if scenario.controller.kind != "dsc":
        raise ScenarioError("controller.kind", '"dsc" (codegen writes the DSC controller)',
                            scenario.controller.kind)
    options, limits = scenario.controller, scenario.actuator
    fns = {"init": controller_init_function(gains=g, options=options),
           "step": controller_step_function(discretization=discretization, gains=g, h=h,
                                            options=options, limits=limits),
           "rhs": controller_rhs_function(gains=g, options=options, limits=limits),
           "info": controller_info_function(discretization=discretization, gains=g, h=h,
                                            limits=limits)}
    stats = {"step": operation_count(fns["step"]), "init": operation_count(fns["init"]),
             "rhs": operation_count(fns["rhs"]),
             "in_place": in_place_safe(fns["step"], "xc", "xc_next")}
    files: dict = {}
    src, hdr = _casadi_c("dsc_controller", [fns["init"], fns["step"], fns["rhs"], fns["info"]],
                         real, int_type)
    stats["returns_zero"] = returns_only_zero(src)
    files["dsc_controller.h"] = _header("dsc_controller", banner,
                                        _controller_doc(fns, opts, scenario, stats), hdr)
    files["dsc_controller.c"] = banner + src
    sources = ["dsc_controller.c"]
    saved = {"dsc_controller_step": fns["step"], "dsc_controller_init": fns["init"]}
    if with_plant:
        title = "plant_rhs: robot kinematics (6), dynamics (7) and DC motors (8)."
        if scenario.actuator.i_max is not None:
            title += (" With the drive's current limit i_max = ("
                      + ", ".join(repr(float(v)) for v in scenario.actuator.i_max)
                      + ") A: dia_i/dt = 0 while |ia_i| >= i_max,i and pushed further out.")
        saved["plant_rhs"] = _one("plant_rhs", plant_function(limits=scenario.actuator), files,
                                  banner, real, int_type, title)
        stats["plant"] = operation_count(saved["plant_rhs"])
        sources.append("plant_rhs.c")
    if harness:
        _one("dsc_reference", reference_function(scenario.reference), files, banner, real,
             int_type, f"dsc_reference: reference robot (9) driven by the schedule of scenario "
                       f"'{c_comment(scenario.name)}'.")
        sources.append("dsc_reference.c")
        files["closed_loop.c"] = banner + _harness(scenario, gains, real)
    mutable = [m for n in sources for m in static_mutable_data(files[n])]
    if mutable:  # the headers promise re-entrancy
        raise GeneratedCodeError(f"static mutable data in generated C: {mutable}")
    if casadi_files:
        files.update(_saved(saved))
    files["README.md"] = _readme(scenario, opts, stats, sorted([*files, "Makefile",
                                                                "CMakeLists.txt"]))
    files["Makefile"] = _template("Makefile.in", SOURCES=" ".join(sources),
                                  RUN="closed_loop.csv" if harness else "",
                                  HARNESS="closed_loop" if harness else "")
    files["CMakeLists.txt"] = _template(
        "CMakeLists.txt.in", SOURCES=" ".join(sources),
        HARNESS=("add_executable(closed_loop closed_loop.c)\n"
                 "target_link_libraries(closed_loop PRIVATE dsc)\n") if harness else "")
    return Generated(files, {**opts, "casadi_files": casadi_files}, stats)


def _one(name: str, fn: ca.Function, files: dict, banner: str, real: str, int_type: str,
         title: str) -> ca.Function:
    """``fn`` renamed ``name`` (with CSE) into ``files`` as ``name.c/.h``; returns it."""
    args = fn.sx_in()
    fn = ca.Function(name, args, fn(*args), fn.name_in(), fn.name_out(), {"cse": True})
    src, hdr = _casadi_c(name, [fn], real, int_type)
    files[f"{name}.h"] = _header(name, banner, _simple_doc(title, fn), hdr)
    files[f"{name}.c"] = banner + src
    return fn


def _saved(functions: dict) -> dict:
    """``name.casadi`` → text of ``casadi.Function.save`` (ASCII, the same for the same Function)."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, fn in functions.items():
            path = Path(tmp, f"{name}.casadi")
            fn.save(str(path))
            out[path.name] = path.read_bytes().decode("ascii")
    return out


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
