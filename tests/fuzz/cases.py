"""Deterministic fuzz cases: mutated scenario files and bad options of every subcommand.

Everything is generated from the shipped ``paper`` scenario with a fixed
``random.Random`` seed, so a case id names the same input on every run and
machine.  The base scenario is shortened to 0.05 s (50 RK4 steps), so an input
that is accepted costs a fraction of a second.

Cases whose *valid* reading is a large piece of work (a tiny ``dt``, a huge
``duration``, a 10⁹-run study) are in :func:`work_size_cases`: they must be
refused by a budget before anything is allocated, and run as subprocesses
under a memory limit (``test_process_fuzz.py``), so a missing budget cannot
take the test process down.
"""

from __future__ import annotations

import copy
import datetime
import random
import tomllib
from importlib import resources

import tomli_w

from .cases_realism import realism_cases
from .harness import Case

__all__ = ["base_document", "base_text", "scenario_cases", "random_scenario_cases",
           "option_cases", "loader_cases_for_every_command", "work_size_cases", "SEED"]

#: The one seed of the generated cases.
SEED = 20100612
#: Simulated time of the base scenario (s): 50 steps of the paper's dt.
DURATION = 0.05

_NAN, _INF = float("nan"), float("inf")


def base_document() -> dict:
    """The paper scenario as a dict, shortened to :data:`DURATION`, with a [controller] table."""
    text = resources.files("dsclab.design").joinpath("scenarios/paper.toml").read_text("utf-8")
    doc = tomllib.loads(text)
    doc["simulation"]["duration"] = DURATION
    doc["controller"] = {"kind": "dsc", "adaptation": "sigma", "nu": [0.001] * 4,
                         "ahat_max": [100.0] * 4}
    return doc


def base_text() -> bytes:
    """:func:`base_document` as TOML bytes."""
    return tomli_w.dumps(base_document()).encode()


def _dumps(doc) -> bytes:
    return tomli_w.dumps(doc).encode()


# -- the schema, as paths into the document ----------------------------------------------
def _number_fields(doc) -> list[tuple]:
    paths = [("physical", k) for k in doc["physical"]] + [("gains", k) for k in doc["gains"]]
    paths += [("disturbance", "variance"), ("disturbance", "hold")]
    paths += [("simulation", k) for k in ("duration", "dt", "max_abs", "rtol", "atol")]
    for i in range(len(doc["reference"]["segments"])):
        for k in ("t_start", "t_end", "v_offset", "v_amplitude", "v_period", "omega_gain",
                  "omega_offset"):
            if i in (0, 1) or k in ("t_start", "t_end"):
                paths.append(("reference", "segments", i, k))
    for k, n in (("robot", 3), ("reference", 3), ("wheel_velocity", 2), ("current", 2),
                 ("ahat", 4)):
        paths += [("initial", k, j) for j in range(n)]
    paths += [("controller", k, j) for k in ("nu", "ahat_max") for j in range(4)]
    paths += [("initial", k, j) for k in ("x2f", "x3f") for j in range(2)]
    paths += [("figure_time_offset",)]
    return paths


_VECTORS = {("initial", "robot"): 3, ("initial", "reference"): 3,
            ("initial", "wheel_velocity"): 2, ("initial", "current"): 2,
            ("initial", "ahat"): 4, ("controller", "nu"): 4, ("controller", "ahat_max"): 4,
            ("initial", "x2f"): 2, ("initial", "x3f"): 2}
#: Optional vectors the base document leaves out (the filters then start on their inputs):
#: a mutation of one element first writes this valid vector.
_OPTIONAL_VECTORS = {("initial", "x2f"): [0.0, 0.0], ("initial", "x3f"): [0.0, 0.0]}
_CHOICES = {("disturbance", "kind"): "gaussian", ("simulation", "integrator"): "auto",
            ("simulation", "discretization"): "continuous", ("controller", "kind"): "dsc",
            ("controller", "adaptation"): "sigma"}
_TABLES = ("physical", "gains", "initial", "disturbance", "simulation", "controller", "reference")
_REQUIRED = [("name",), ("physical",), ("gains",), ("reference",), ("reference", "segments"),
             ("disturbance", "kind"), ("reference", "segments", 0, "t_start"),
             ("reference", "segments", 3, "t_end"), ("initial", "ahat")]

#: Bad (or edge) values of a number field, by label.  Huge and tiny values of the
#: fields that set the work size (dt, duration, hold) are left to work_size_cases.
NUMBER_VALUES = {
    "nan": _NAN, "inf": _INF, "-inf": -_INF, "zero": 0.0, "negzero": -0.0, "neg": -1.0,
    "huge": 1e308, "denormal": 5e-324, "tiny": 1e-300, "big": 1e12,
    "int-too-big": 10 ** 400, "int64max": 2 ** 63 - 1, "int64min": -(2 ** 63), "bool": True,
    "string": "3.0", "empty-string": "", "array": [1.0], "table": {"value": 1.0},
    "datetime": datetime.datetime(2010, 6, 12, 0, 0), "time": datetime.time(12, 0),
}
_WORK_FIELDS = {("simulation", "duration"), ("simulation", "dt"), ("disturbance", "hold")}
_WORK_LABELS = {"huge", "denormal", "tiny", "big", "int64max"}
_REFUSED_LABELS = {"nan", "inf", "-inf", "int-too-big", "bool", "string", "empty-string",
                   "array", "table", "datetime", "time"}

STRING_VALUES = {
    "empty": "", "int": 1, "array": ["x"], "c-comment": "x */ int evil(void){return 1;} /* y",
    "html": "<script>alert(1)</script><img src=x onerror=alert(2)>",
    "mathtext": "$\\frac{1}{$ and $x_", "mathtext-ok": "$x^2$", "nul": "a\x00b",
    "newlines": "a\nb\r\nc", "bidi": "\u202egnp.exe", "long": "n" * 100_000,
    "quotes": "\"'`${HOME}$(echo x)", "percent": "%s%n%x {0} {name}",
    "replacement-bom": "\ufffd\ufeff", "emoji": "robot \U0001f916",
}
CHOICE_VALUES = {"upper": "RK4", "empty": "", "garbage": "garbage", "int": 1,
                 "array": ["rk4"], "bool": False, "space": " rk4"}
VECTOR_VALUES = {"empty": [], "short": "n-1", "long": "n+1", "scalar": 0.5, "string": "1,2,3",
                 "nested": "nested", "nan": "nan", "strings": "strings", "table": {"x": 1.0},
                 "mixed": "mixed"}


def _get(doc, path):
    for p in path[:-1]:
        doc = doc[p]
    return doc, path[-1]


def _set(doc, path, value):
    vector = _OPTIONAL_VECTORS.get(tuple(path[:2])) if len(path) == 3 else None
    if vector is not None and path[1] not in doc[path[0]]:
        doc[path[0]][path[1]] = list(vector)
    d, k = _get(doc, path)
    d[k] = value


def _delete(doc, path):
    d, k = _get(doc, path)
    del d[k]


def _pid(path) -> str:
    return ".".join(str(p) for p in path)


def _vector(label, n):
    return {"short": [1.0] * (n - 1), "long": [1.0] * (n + 1), "nested": [[1.0] * n],
            "nan": [_NAN] * n, "strings": ["1"] * n, "mixed": [1.0] * (n - 1) + ["x"]}.get(
        label, VECTOR_VALUES.get(label))


def _nested(depth: int, kind: str) -> bytes:
    if kind == "array":
        return b"name = 'deep'\nx = " + b"[" * depth + b"]" * depth + b"\n"
    return b"name = 'deep'\nx = " + b"{a = " * depth + b"1" + b"}" * depth + b"\n"


def _raw_cases(base: bytes) -> dict[str, bytes]:
    rng = random.Random(SEED)
    text = base.decode()
    lines = text.splitlines(keepends=True)
    return {
        "raw-empty": b"", "raw-whitespace": b" \n\t\n", "raw-comment-only": b"# nothing\n",
        "raw-not-utf8": b"name = \"\xff\xfe\"\n" + base,
        "raw-latin1-name": base.replace(b'name = "paper"', 'name = "pap\u00e9r"'.encode("latin-1")),
        "raw-utf16": text.encode("utf-16"), "raw-utf8-bom": b"\xef\xbb\xbf" + base,
        "raw-binary": bytes(rng.randrange(256) for _ in range(4096)),
        "raw-nul-bytes": base[:200] + b"\x00" * 64 + base[200:],
        "raw-gzip-magic": b"\x1f\x8b\x08\x00" + bytes(rng.randrange(256) for _ in range(512)),
        "raw-elf-magic": b"\x7fELF\x02\x01\x01" + bytes(64),
        "raw-duplicate-key": base.replace(b"[gains]\n", b"[gains]\nk1 = 1.0\n", 1),
        "raw-duplicate-table": base + b"\n[physical]\nR = 0.75\n",
        "raw-duplicate-name": b'name = "a"\n' + base,
        "raw-invalid-syntax": base.replace(b"k1 = 3.0", b"k1 = = 3.0"),
        "raw-unterminated-string": base.replace(b'name = "paper"', b'name = "paper'),
        "raw-truncated": base[: len(base) // 2],
        "raw-crlf": base.replace(b"\n", b"\r\n"), "raw-cr-only": base.replace(b"\n", b"\r"),
        "raw-deep-array-1000": _nested(1000, "array"),
        "raw-deep-array-100000": _nested(100_000, "array"),
        "raw-deep-table-1000": _nested(1000, "table"),
        "raw-deep-table-100000": _nested(100_000, "table"),
        "raw-long-line": base + b"\n# " + b"x" * 2_000_000 + b"\n",
        "raw-many-keys": base.replace(b"[gains]\n", b"[gains]\n" + b"".join(
            b"u%d = 1\n" % i for i in range(20_000)), 1),
        "raw-int-too-big": base.replace(b"k1 = 3.0", b"k1 = 1" + b"0" * 400),
        "raw-int-5000-digits": base.replace(b"k1 = 3.0", b"k1 = 1" + b"0" * 5000),
        "raw-float-overflow": base.replace(b"k1 = 3.0", b"k1 = 1e999"),
        "raw-float-underscore": base.replace(b"k1 = 3.0", b"k1 = 3_0.0"),
        "raw-hex-int": base.replace(b"k1 = 3.0", b"k1 = 0x3"),
        "raw-shuffled-lines": "".join(rng.sample(lines, len(lines))).encode(),
        "raw-segments-as-table": base.replace(b"[[reference.segments]]", b"[reference.segments]", 1),
        "raw-array-of-tables-mixed": base + b"\n[[physical]]\nR = 1\n",
    }


def scenario_cases() -> list[Case]:
    """One mutation per case: every field, every kind of bad value, every raw-file fault."""
    base = base_document()
    cases: list[Case] = []

    def add(cid, doc_or_bytes, note=""):
        body = doc_or_bytes if isinstance(doc_or_bytes, bytes) else _dumps(doc_or_bytes)
        cases.append(Case(cid, _SIMULATE, body, note=note))

    add("scenario-valid", base, "the base scenario: must run (exit 0)")
    for path in _number_fields(base):
        for label, value in NUMBER_VALUES.items():
            if path in _WORK_FIELDS and label in _WORK_LABELS:
                continue
            if path[0] == "reference" and label not in _REFUSED_LABELS:
                continue    # a valid schedule compiles anew (seconds): _segment_cases has a few
            doc = copy.deepcopy(base)
            _set(doc, path, value)
            add(f"num-{_pid(path)}-{label}", doc)
    for path in (("name",), ("description",), ("assumptions", 0)):
        for label, value in STRING_VALUES.items():
            doc = copy.deepcopy(base)
            _set(doc, path, value)
            add(f"str-{_pid(path)}-{label}", doc)
    for path, good in _CHOICES.items():
        for label, value in CHOICE_VALUES.items():
            doc = copy.deepcopy(base)
            _set(doc, path, good.upper() if label == "upper" else value)
            add(f"choice-{_pid(path)}-{label}", doc)
    for path, n in _VECTORS.items():
        for label in VECTOR_VALUES:
            doc = copy.deepcopy(base)
            _set(doc, path, _vector(label, n))
            add(f"vec-{_pid(path)}-{label}", doc)
    for label, value in {"neg": -1, "float": 1.5, "huge": 2 ** 64, "int-too-big": 10 ** 400,
                         "string": "0", "bool": True, "nan": _NAN}.items():
        doc = copy.deepcopy(base)
        doc["disturbance"]["seed"] = value
        add(f"seed-{label}", doc)
    for path in _REQUIRED:
        doc = copy.deepcopy(base)
        _delete(doc, path)
        add(f"missing-{_pid(path)}", doc)
    for table in ("",) + _TABLES:
        doc = copy.deepcopy(base)
        (doc[table] if table else doc)["unknown_key"] = 1.0
        add(f"unknown-key-{table or 'top'}", doc)
        if table:
            for label, value in {"scalar": 1.0, "string": "x", "array": [1.0],
                                 "empty-table": {}}.items():
                doc = copy.deepcopy(base)
                doc[table] = value
                add(f"table-{table}-{label}", doc)
    doc = copy.deepcopy(base)
    doc["reference"]["segments"][0]["unknown_key"] = 1.0
    add("unknown-key-segment", doc)
    cases += _segment_cases(base)
    cases += _combination_cases(base)
    cases += _optional_field_cases(base)
    cases += realism_cases(base, argv=_SIMULATE, dumps=_dumps)
    for cid, body in _raw_cases(_dumps(base)).items():
        add(cid, body)
    return cases


def _optional_field_cases(base) -> list[Case]:
    """The optional fields a fitted scenario sets, each refused value: exit 2, one line."""
    bad = {"short": [0.0], "long": [0.0] * 3, "string": "0,0", "nan": [_NAN, 0.0],
           "bool": [True, False], "table": {"x": 0.0}}
    cases = []
    for name in ("x2f", "x3f"):
        for label, value in bad.items():
            doc = copy.deepcopy(base)
            doc["initial"][name] = value
            cases.append(Case(f"refuse-initial.{name}-{label}", _SIMULATE, _dumps(doc),
                              expect=(2,)))
        doc = copy.deepcopy(base)
        doc["initial"][name] = [0.0, 0.0]
        doc["controller"]["kind"] = "backstepping"      # it has no filters to start
        cases.append(Case(f"refuse-initial.{name}-backstepping", _SIMULATE, _dumps(doc),
                          expect=(2,)))
    for label, value in {"nan": _NAN, "inf": _INF, "1.5": 1.5, "-1.01": -1.01, "string": "0.1",
                         "bool": True, "1e300": 1e300}.items():
        doc = copy.deepcopy(base)
        doc["figure_time_offset"] = value
        cases.append(Case(f"refuse-figure_time_offset-{label}", _SIMULATE, _dumps(doc),
                          expect=(2,)))
    doc = copy.deepcopy(base)
    doc["figure_time_offset"] = -0.02
    doc["initial"].update(x2f=[-3.5, 6.6], x3f=[0.0, 0.0])
    cases.append(Case("optional-fields-valid", _SIMULATE, _dumps(doc), expect=(0,),
                      note="x2f, x3f and figure_time_offset set: must run"))
    return cases


def _segment_cases(base) -> list[Case]:
    segs = base["reference"]["segments"]
    variants = {
        "empty": [], "one-short": [{"t_start": 0.0, "t_end": 0.01, "v_offset": 0.5}],
        "gap": [segs[0], {**segs[1], "t_start": 6.0}],
        "overlap": [segs[0], {**segs[1], "t_start": 4.0}],
        "backwards": [{**segs[0], "t_end": -1.0}], "zero-length": [{**segs[0], "t_end": 0.0}],
        "not-at-zero": [{**segs[0], "t_start": 1.0}],
        "amplitude-no-period": [{**segs[0], "v_period": 0.0}],
        "amplitude-negative-period": [{**segs[0], "v_period": -10.0}],
        "tiny-period": [{**segs[0], "v_period": 1e-300}],
        "scalar-item": [1.0], "string-item": ["segment"], "nested-array-item": [[segs[0]]],
        "reversed": list(reversed(segs)),
        "many": [{"t_start": float(i), "t_end": float(i + 1), "v_offset": 0.5}
                 for i in range(5000)],
        "nan-start": [{**segs[0], "t_start": _NAN}], "inf-end": [{**segs[0], "t_end": _INF}],
        "huge-omega": [{**segs[0], "omega_gain": 1e300, "omega_offset": 1e300}],
        "huge-speed": [{**segs[0], "v_offset": 1e300}],
    }
    cases = []
    for label, value in variants.items():
        doc = copy.deepcopy(base)
        doc["reference"]["segments"] = value
        cases.append(Case(f"segments-{label}", _SIMULATE, _dumps(doc)))
    return cases


def _combination_cases(base) -> list[Case]:
    combos = {
        "euler-with-cvodes": {"simulation": {"discretization": "euler", "integrator": "cvodes"}},
        "euler-integrator": {"simulation": {"integrator": "euler"}},
        "euler-integrator-sampled": {"simulation": {"integrator": "euler",
                                                    "discretization": "rk4"}},
        "euler-integrator-backstepping": {"simulation": {"integrator": "euler"},
                                          "controller": {"kind": "backstepping"}},
        "backstepping-sampled": {"simulation": {"discretization": "rk4"},
                                 "controller": {"kind": "backstepping"}},
        "dt-above-duration": {"simulation": {"dt": 0.1, "duration": 0.05}},
        "dt-not-dividing": {"simulation": {"dt": 0.03, "duration": 0.05}},
        "tiny-max-abs": {"simulation": {"max_abs": 1e-9}},
        "cvodes": {"simulation": {"integrator": "cvodes"}},
        "cvodes-noise-off": {"simulation": {"integrator": "cvodes"},
                             "disturbance": {"kind": "none"}},
        "cvodes-loose": {"simulation": {"integrator": "cvodes", "rtol": 0.5, "atol": 0.5}},
        "cvodes-tight": {"simulation": {"integrator": "cvodes", "rtol": 1e-300, "atol": 1e-300}},
        "euler-discretized": {"simulation": {"discretization": "euler"}},
        "projection-zero-max": {"controller": {"adaptation": "projection",
                                               "ahat_max": [1e-300] * 4}},
        "emod-huge-nu": {"controller": {"adaptation": "e-mod", "nu": [1e300] * 4}},
        "backstepping": {"controller": {"kind": "backstepping"}},
        "huge-variance": {"disturbance": {"variance": 1e300}},
        "hold-above-duration": {"disturbance": {"hold": 10.0}},
        "noise-none-with-fields": {"disturbance": {"kind": "none", "variance": 0.0}},
        "robot-far-away": {"initial": {"robot": [1e8, -1e8, 1e8]}},
        "huge-initial-current": {"initial": {"current": [1e300, -1e300]}},
        "huge-gains": {"gains": {k: 1e300 for k in ("k1", "k2", "k3", "k4", "k5")}},
        "tiny-taus": {"gains": {"tau2": 1e-300, "tau3": 1e-300}},
        "huge-gammas": {"gains": {"gamma1": 1e300, "gamma2": 1e300}},
        "massless": {"physical": {"m_c": 1e-300, "m_w": 1e-300, "I_c": 1e-300,
                                  "I_w": 1e-300, "I_m": 1e-300}},
    }
    cases = []
    for label, change in combos.items():
        doc = copy.deepcopy(base)
        for table, values in change.items():
            doc[table].update(values)
        cases.append(Case(f"combo-{label}", _SIMULATE, _dumps(doc)))
    return cases


def random_scenario_cases(n: int, *, seed: int = SEED) -> list[Case]:
    """``n`` scenarios with 1–4 random mutations each (values from the tables above)."""
    rng = random.Random(seed)
    base = base_document()
    numbers = _number_fields(base)
    pools = list(NUMBER_VALUES.items()) + [("small", 1e-3), ("one", 1.0), ("large", 1e3)]
    cases = []
    for i in range(n):
        doc = copy.deepcopy(base)
        what = []
        for _ in range(rng.randint(1, 4)):
            r = rng.random()
            if r < 0.6:
                path = rng.choice(numbers)
                label, value = rng.choice(pools)
                if (path in _WORK_FIELDS and label in _WORK_LABELS | {"small", "large"}
                        or path[0] == "reference" and label not in _REFUSED_LABELS):
                    label, value = "nan", _NAN
                try:
                    _set(doc, path, value)
                except (KeyError, IndexError, TypeError):
                    continue
            elif r < 0.75:
                path = rng.choice(list(_CHOICES))
                label, value = rng.choice(list(CHOICE_VALUES.items()))
                _set(doc, path, value)
            elif r < 0.85:
                path = rng.choice(list(_VECTORS))
                label = rng.choice(list(VECTOR_VALUES))
                _set(doc, path, _vector(label, _VECTORS[path]))
            else:
                path = rng.choice(_REQUIRED)
                label = "deleted"
                try:
                    _delete(doc, path)
                except (KeyError, IndexError, TypeError):
                    continue
            what.append(f"{_pid(path)}={label}")
        cases.append(Case(f"random-{i:03d}", _SIMULATE, _dumps(doc), note=", ".join(what)))
    return cases


#: simulate with the case's scenario file; figures are drawn unless the test stubs them.
_SIMULATE = ("simulate", "--scenario", "{scenario}", "--out", "{dir}/out", "--progress", "off")

#: Bad values of a number option (each a separate case).
BAD_NUMBERS = {"empty": "", "nan": "nan", "inf": "inf", "-inf": "-inf", "neg": "-1",
               "zero": "0", "overflow": "1e309", "denormal": "5e-324", "word": "abc",
               "hex": "0x10", "underscore": "1_0", "space": " 1 ", "unicode-digit": "\u0661",
               "int-5000-digits": "9" * 5000, "comma": "1,5", "percent": "5%",
               "dash": "-", "nul": "1\x00", "fraction": "1/2"}
BAD_CHOICES = {"empty": "", "upper": "ON", "garbage": "garbage", "list": "on,off"}
BAD_PATHS = {"empty": "", "nul": "a\x00b", "long-name": "n" * 300,
             "under-a-file": "{dir}/afile/sub", "a-file": "{dir}/afile",
             "dev-null": "/dev/null"}


def _opt_cases(cmd, base_argv, options, *, note="") -> list[Case]:
    out = []
    for opt, kind in options.items():
        values = (kind if isinstance(kind, dict) else
                  {"number": BAD_NUMBERS, "choice": BAD_CHOICES, "path": BAD_PATHS}[kind])
        for label, value in values.items():
            files = (("afile", b"not a directory\n"),) if "afile" in value else ()
            out.append(Case(f"opt-{cmd}-{opt.lstrip('-')}-{label}",
                            (*base_argv, opt, value), base_text(), files=files, note=note))
        out.append(Case(f"opt-{cmd}-{opt.lstrip('-')}-missing-value", (*base_argv, opt),
                        base_text()))
    out.append(Case(f"opt-{cmd}-unknown-option", (*base_argv, "--bogus", "1"), base_text()))
    out.append(Case(f"opt-{cmd}-help", (cmd, "--help")))
    return out


_SIM_BASE = ("simulate", "--scenario", "{scenario}", "--out", "{dir}/out", "--progress", "off")
_SWEEP_BASE = ("sweep", "--scenario", "{scenario}", "--vary", "k1=2,3", "--workers", "1",
               "--no-plots", "--out", "{dir}/out", "--progress", "off")
_SR_BASE = ("sample-rate", "--scenario", "{scenario}", "--after", "0", "--max-sample-time",
            "0.002", "--out", "{dir}/out", "--progress", "off")
_AW_BASE = ("antiwindup", "--scenario", "{scenario}", "--u-max", "12", "--after", "0",
            "--out", "{dir}/out", "--progress", "off")
_MC_BASE = ("montecarlo", "--scenario", "{scenario}", "--n", "2", "--t0", "0", "--worst", "0",
            "--workers", "1", "--out", "{dir}/out", "--progress", "off")
_SENS_BASE = ("sensitivity", "--scenario", "{scenario}", "--t0", "0", "--workers", "1",
              "--out", "{dir}/out", "--progress", "off")
_GEN_BASE = ("codegen", "--scenario", "{scenario}", "--out", "{dir}/out")
_GUAR_BASE = ("guarantee", "--scenario", "{scenario}", "--starts", "1", "--out", "{dir}/out",
              "--progress", "off")
_TUNE_BASE = ("tune", "--scenario", "{scenario}", "--t0", "0", "--vary", "k1", "--starts", "1",
              "--max-iter", "1", "--seeds", "1", "--validation-seeds", "0", "--workers", "1",
              "--out", "{dir}/out", "--progress", "off")
_ANA_BASE = ("analyze", "--scenario", "{scenario}", "--progress", "off")
_FIT_BASE = ("fit", "--scenario", "{scenario}", "--starts", "1", "--screen", "1",
             "--max-evaluations", "1", "--workers", "1", "--out", "{dir}/out", "--progress", "off")

#: --vary specs, valid-but-odd and malformed.
VARY_SPECS = {
    "no-spec": "k1=", "no-equals": "k1", "no-name": "=1:2:3", "unknown-name": "k9=1:2:2",
    "log-zero": "k1=log:0:1:3", "log-negative": "k1=log:-1:1:3", "log-short": "k1=log:1:2",
    "n-zero": "k1=1:2:0", "n-negative": "k1=1:2:-3", "n-float": "k1=1:2:2.5",
    "n-huge-digits": "k1=1:2:" + "9" * 5000, "lo-above-hi": "k1=5:1:3", "lo-eq-hi": "k1=2:2:3",
    "nan": "k1=nan:1:3", "inf": "k1=1:inf:3", "list-repeat": "k1=1,1", "list-empty": "k1=,",
    "list-negative": "k1=-1,2", "list-nan": "k1=nan,2", "list-word": "k1=a,b",
    "colons": "k1=:::", "spaces": "k1 = 1 : 2 : 2", "tau-zero": "tau2=0:0.1:3",
    "physical": "m_c=20,40", "sigma-group": "sigma=0.001,0.002", "unicode": "k\u0131=1,2",
    "equals-twice": "k1=1=2", "huge-value": "k1=1e308,1e300", "overflow": "k1=1e309,2",
}


def option_cases() -> list[Case]:
    """Bad values of every option of every subcommand, plus the top-level ones.

    The baseline argv of each command is a cheap valid run on the 0.05 s
    scenario; each case changes one option.  Commands whose valid run is long
    (check, complexity, report, paper, analyze) get only values that must be
    refused before the work starts.
    """
    cases = [Case("top-no-args", ()), Case("top-version", ("--version",)),
             Case("top-help", ("--help",)), Case("top-unknown-command", ("nosuch",)),
             Case("top-unknown-option", ("--bogus",)), Case("top-empty-command", ("",))]
    cases += _opt_cases("simulate", _SIM_BASE, {
        "--dt": "number", "--duration": "number", "--seed": "number", "--noise": "choice",
        "--integrator": "choice", "--controller": "choice", "--adaptation": "choice",
        "--discretization": "choice", "--progress": "choice", "--out": "path",
        "--scenario": {**BAD_PATHS, "missing": "{dir}/nope.toml", "dir": "{dir}",
                       "builtin-typo": "Paper"},
        "--controller-lib": {**BAD_PATHS, "missing": "{dir}/nope.so",
                             "not-a-library": "{scenario}"}})
    cases += [Case("opt-simulate-dt-above-duration", (*_SIM_BASE, "--dt", "0.1"), base_text()),
              Case("opt-simulate-huge-seed", (*_SIM_BASE, "--seed", str(2 ** 70)), base_text()),
              Case("opt-simulate-backstepping-euler", (*_SIM_BASE, "--controller", "backstepping",
                                                       "--discretization", "euler"), base_text()),
              Case("opt-simulate-cvodes", (*_SIM_BASE, "--integrator", "cvodes"), base_text()),
              Case("opt-simulate-euler", (*_SIM_BASE, "--integrator", "euler"), base_text()),
              Case("opt-simulate-cvodes-noise-off", (*_SIM_BASE, "--integrator", "cvodes",
                                                     "--noise", "off"), base_text()),
              Case("opt-simulate-diverges", (*_SIM_BASE, "--dt", "0.03"), base_text()),
              Case("opt-simulate-abbreviated", ("simulate", "--scen", "{scenario}", "--dur",
                                                "0.02", "--out", "{dir}/out"), base_text()),
              Case("opt-simulate-repeated", (*_SIM_BASE, "--dt", "0.001", "--dt", "0.002"),
                   base_text())]
    cases += _opt_cases("sweep", _SWEEP_BASE, {
        "--vary": VARY_SPECS, "--seeds": "number", "--workers": "number", "--block": "number",
        "--duration": "number", "--t0": {**BAD_NUMBERS, "beyond-duration": "1000"},
        "--noise": "choice", "--progress": "choice", "--out": "path",
        "--scheduler": {"garbage": "garbage:::", "empty": "", "no-port": "tcp://",
                        "bad-scheme": "ftp://x:1", "nul": "tcp://a\x00b:1"}})
    cases += [Case("opt-sweep-no-vary", ("sweep", "--scenario", "{scenario}", "--out",
                                         "{dir}/out"), base_text()),
              Case("opt-sweep-oat-and-grid", (*_SWEEP_BASE, "--oat", "--grid"), base_text()),
              Case("opt-sweep-resume-and-force", (*_SWEEP_BASE, "--resume", "--force"),
                   base_text()),
              Case("opt-sweep-resume-empty", (*_SWEEP_BASE, "--resume"), base_text()),
              Case("opt-sweep-grid-3", (*_SWEEP_BASE, "--vary", "k2=2,3", "--vary", "k3=1,2",
                                        "--grid"), base_text()),
              Case("opt-sweep-same-twice", (*_SWEEP_BASE, "--vary", "k1=4,5"), base_text()),
              Case("opt-sweep-diverging-point", (*_SWEEP_BASE[:4], "k1=2,1e6",
                                                 *_SWEEP_BASE[5:]), base_text())]
    cases += _opt_cases("sample-rate", _SR_BASE, {
        "--factor": "number", "--after": {**BAD_NUMBERS, "beyond": "1000"},
        "--max-sample-time": {**BAD_NUMBERS, "below-dt": "0.0001", "beyond": "1000"},
        "--progress": "choice", "--out": "path"})
    cases += _opt_cases("antiwindup", _AW_BASE, {
        "--u-max": BAD_NUMBERS, "--after": {**BAD_NUMBERS, "beyond": "1000"},
        "--progress": "choice", "--out": "path"})
    cases += _opt_cases("montecarlo", _MC_BASE, {
        "--n": "number", "--spread": {**BAD_NUMBERS, "120%": "120%", "100%": "100%",
                                      "-5%": "-5%", "nan%": "nan%", "pct-only": "%",
                                      "one": "1", "double-pct": "5%%"},
        "--seed": "number", "--band": "number", "--t0": {**BAD_NUMBERS, "beyond": "1000"},
        "--worst": "number", "--workers": "number", "--progress": "choice", "--out": "path"})
    cases += [Case("opt-montecarlo-zero-spread", (*_MC_BASE, "--spread", "0"), base_text()),
              Case("opt-montecarlo-worst-more-than-n", (*_MC_BASE, "--worst", "50"),
                   base_text())]
    ranges = {"valid": b"[ranges]\nk1 = [2.0, 4.0]\n", "empty": b"",
              "no-table": b"k1 = [2.0, 4.0]\n", "unknown": b"[ranges]\nk9 = [1.0, 2.0]\n",
              "reversed": b"[ranges]\nk1 = [4.0, 2.0]\n", "nan": b"[ranges]\nk1 = [nan, 2.0]\n",
              "negative": b"[ranges]\nk1 = [-1.0, 2.0]\n", "three": b"[ranges]\nk1 = [1, 2, 3]\n",
              "factor-zero": b"[ranges]\nk1 = {factor = 0}\n",
              "factor-below-one": b"[ranges]\nk1 = {factor = 0.5}\n",
              "bad-scale": b'[ranges]\nk1 = {low = 1, high = 2, scale = "exp"}\n',
              "log-zero": b'[ranges]\nk1 = {low = 0, high = 2, scale = "log"}\n',
              "int-too-big": b"[ranges]\nk1 = [1, 1" + b"0" * 400 + b"]\n",
              "not-utf8": b"[ranges]\nk1 = [1.0, 2.0] # \xff\n",
              "binary": bytes(range(256)), "deep": b"[ranges]\nk1 = " + b"[" * 5000 + b"]" * 5000,
              "string": b'[ranges]\nk1 = "2..4"\n', "dummy-only": b"[ranges]\ndummy = [0, 1]\n"}
    for label, body in ranges.items():
        cases.append(Case(f"opt-sensitivity-ranges-{label}",
                          (*_SENS_BASE, "--method", "morris", "--n", "2", "--ranges",
                           "{dir}/ranges.toml"), base_text(), files=(("ranges.toml", body),)))
    cases += _opt_cases("guarantee", _GUAR_BASE, {
        "--mu": "number", "--starts": "number", "--seed": "number", "--format": "choice",
        "--progress": "choice", "--out": "path"})
    cases += _opt_cases("tune", _TUNE_BASE, {
        "--seeds": "number", "--u-max": "number", "--starts": "number", "--max-iter": "number",
        "--validation-seeds": "number", "--energy-weight": "number", "--t0": "number",
        "--objective": {**BAD_CHOICES, "not-smooth": "max_u"}, "--out": "path",
        "--vary": {"empty": "", "unknown": "k9", "comma-only": ",", "twice": "k1,k1",
                   "nul": "k1\x00", "long": "k1," * 2000}})
    cases += [Case("opt-tune-vary-and-all", (*_TUNE_BASE, "--all"), base_text())]
    cases += _opt_cases("fit", _FIT_BASE, {
        "--starts": "number", "--screen": "number", "--max-evaluations": "number",
        "--seed": "number", "--until": "number", "--workers": "number", "--progress": "choice",
        "--out": "path",
        "--release": {"empty": "", "unknown": "k9", "always-free": "delta1", "twice": "k1",
                      "prior-zero": "k1=0", "prior-negative": "k1=-5%", "prior-word": "k1=abc",
                      "prior-nan": "k1=nan", "prior-huge": "k1=1e400%", "nul": "k1\x00",
                      "long": "k" * 5000, "unicode": "k\u0131"},
        "--hypotheses": {"missing": "{dir}/nope.toml", "dir": "{dir}", "nul": "a\x00b",
                         "empty-path": "", "bad": "{dir}/h.toml"}})
    hyp_files = {"not-toml": b"[[hypothesis]\n", "no-table": b"name = 'x'\n",
                 "unknown-key": b"[[hypothesis]]\nname='a'\nintegrator='rk4'\ndt=0.01\n"
                                b"disturbance=false\ncolour=1\n",
                 "bad-dt": b"[[hypothesis]]\nname='a'\nintegrator='rk4'\ndt=0.03\n"
                           b"disturbance=false\n",
                 "hostile-name": b"[[hypothesis]]\nname='<script>alert(1)</script>'\n"
                                 b"integrator='rk4'\ndt=0.01\ndisturbance=false\n",
                 "too-many": b"".join(b"[[hypothesis]]\nname='h%d'\nintegrator='rk4'\n"
                                      b"dt=0.01\ndisturbance=false\n" % i for i in range(40)),
                 "binary": bytes(range(256)),
                 "deep": b"[[hypothesis]]\nname = " + b"[" * 5000 + b"]" * 5000}
    for label, body in hyp_files.items():
        cases.append(Case(f"opt-fit-hypotheses-file-{label}",
                          (*_FIT_BASE, "--hypotheses", "{dir}/h.toml"), base_text(),
                          files=(("h.toml", body),)))
    cases += _opt_cases("sensitivity", _SENS_BASE, {
        "--method": {**BAD_CHOICES, "Morris": "Morris"}, "--n": "number", "--seed": "number",
        "--t0": {**BAD_NUMBERS, "beyond": "1000"}, "--workers": "number",
        "--progress": "choice", "--out": "path",
        "--ranges": {"missing": "{dir}/nope.toml", "dir": "{dir}", "nul": "a\x00b",
                     "empty-path": ""}})
    cases += [Case("opt-sensitivity-local-with-n", (*_SENS_BASE, "--n", "4"), base_text()),
              Case("opt-sensitivity-sobol-not-pow2", (*_SENS_BASE, "--method", "sobol",
                                                      "--n", "3"), base_text()),
              Case("opt-sensitivity-morris-2", (*_SENS_BASE, "--method", "morris", "--n", "2"),
                   base_text())]
    cases += _opt_cases("codegen", _GEN_BASE, {
        "--gains": "choice", "--real": "choice", "--discretization": "choice",
        "--int": "choice", "--out": "path",
        "--scenario": {"missing": "{dir}/nope.toml", "dir": "{dir}", "nul": "a\x00b",
                       "empty": ""}})
    cases += [Case("opt-codegen-no-out", ("codegen",)),
              Case("opt-codegen-twice-no-force", ("codegen", "--scenario", "{scenario}", "--out",
                                                  "{dir}/twice"), base_text(),
                   files=(("twice/dsc_controller.c", b"/* already here */\n"),)),
              Case("opt-codegen-all", (*_GEN_BASE, "--harness", "--casadi", "--gains",
                                       "runtime", "--int", "int32", "--discretization",
                                       "euler"), base_text())]
    cases += _opt_cases("analyze", _ANA_BASE, {
        "--v-r": "number", "--ahat-frozen": "number", "--progress": "choice",
        "--scenario": {"missing": "{dir}/nope.toml", "dir": "{dir}", "not-utf8-file": "{dir}/b"}},
        note="bad values only: a valid analyze takes seconds (slow part)")
    cases += [Case("opt-analyze-ahat-three", (*_ANA_BASE, "--ahat-frozen", "1", "2", "3"),
                   base_text()),
              Case("opt-analyze-ahat-nan", (*_ANA_BASE, "--ahat-frozen", "1", "nan", "1", "1"),
                   base_text())]
    cases += [Case("opt-check-unknown-id", ("check", "--only", "nosuchcheck")),
              Case("opt-check-unknown-and-known", ("check", "--only", "eq36", "nosuchcheck")),
              Case("opt-check-only-empty", ("check", "--only")),
              Case("opt-check-only-empty-string", ("check", "--only", "")),
              Case("opt-check-format-bad", ("check", "--format", "xml")),
              Case("opt-check-progress-bad", ("check", "--progress", "yes")),
              Case("opt-check-help", ("check", "--help")),
              Case("opt-check-expected-missing", ("check", "--only", "eq11", "--expected",
                                                  "{dir}/nope.toml")),
              Case("opt-check-expected-dir", ("check", "--only", "eq11", "--expected", "{dir}")),
              Case("opt-check-expected-malformed", ("check", "--only", "eq11", "--expected",
                                                    "{scenario}"), b"[eq11]\nverdict = 3\n"),
              Case("opt-check-expected-bad-formula", ("check", "--only", "eq14-h2", "--expected",
                                                      "{scenario}"),
                   b'[eq14-h2]\nverdict = "holds if"\ncondition = "__import__(1)"\n'),
              Case("opt-check-expected-not-utf8", ("check", "--only", "eq11", "--expected",
                                                   "{scenario}"), b"\xff\xfe[eq11]\n"),
              Case("opt-check-scenario-missing", ("check", "--only", "eq11", "--scenario",
                                                  "{dir}/nope.toml")),
              Case("opt-check-scenario-bad", ("check", "--only", "eq11", "--scenario",
                                              "{scenario}"), b"name = 1\n"),
              Case("opt-check-scenario-with-write", ("check", "--only", "eq11", "--scenario",
                                                     "paper", "--write-expected",
                                                     "{dir}/e.toml")),
              Case("opt-check-write-expected-dir", ("check", "--only", "eq11",
                                                    "--write-expected", "{dir}")),
              Case("opt-complexity-format-bad", ("complexity", "--format", "xml")),
              Case("opt-complexity-unknown", ("complexity", "--bogus")),
              Case("opt-complexity-help", ("complexity", "--help")),
              Case("opt-report-format-bad", ("report", "--format", "pdf")),
              Case("opt-report-format-empty", ("report", "--format", "")),
              Case("opt-report-format-commas", ("report", "--format", ",,")),
              Case("opt-report-scenario-missing", ("report", "--scenario", "{dir}/nope.toml",
                                                   "--out", "{dir}/out")),
              Case("opt-report-scenario-bad", ("report", "--scenario", "{scenario}", "--out",
                                               "{dir}/out"), b"name = 1\n"),
              Case("opt-report-help", ("report", "--help")),
              Case("opt-paper-scenario-missing", ("paper", "--scenario", "{dir}/nope.toml",
                                                  "--out", "{dir}/out")),
              Case("opt-paper-scenario-bad", ("paper", "--scenario", "{scenario}", "--out",
                                              "{dir}/out"), b"\xff\xfe\x00"),
              Case("opt-paper-progress-bad", ("paper", "--progress", "maybe")),
              Case("opt-paper-help", ("paper", "--help"))]
    return [_with_not_utf8(c) for c in cases]


def _with_not_utf8(case: Case) -> Case:
    if "{dir}/b" in case.argv:
        return Case(case.id, case.argv, case.scenario, case.timeout, case.expect, case.note,
                    case.files + (("b", b"\xff\xfe\xfd"),))
    return case


def loader_cases_for_every_command() -> list[Case]:
    """A few broken scenario files through every command that loads a scenario."""
    broken = {"not-utf8": b"name = \"\xff\"\n", "int-too-big": base_text().replace(
        b"k1 = 3.0", b"k1 = 1" + b"0" * 400), "deep": _nested(100_000, "array"),
        "nu-scalar": base_text().replace(b"nu = [", b"nu = 0.5\nxnu = ["),
        "hold-denormal": base_text().replace(b"hold = 0.001", b"hold = 5e-324")}
    argvs = {"paper": ("paper", "--scenario", "{scenario}", "--out", "{dir}/out"),
             "codegen": _GEN_BASE, "analyze": _ANA_BASE, "sweep": _SWEEP_BASE,
             "montecarlo": _MC_BASE, "sample-rate": _SR_BASE,
             "antiwindup": _AW_BASE, "sensitivity": _SENS_BASE, "guarantee": _GUAR_BASE,
             "tune": _TUNE_BASE, "fit": _FIT_BASE,
             "report": ("report", "--scenario", "{scenario}", "--out", "{dir}/out")}
    return [Case(f"loader-{cmd}-{label}", argv, body, timeout=60.0)
            for cmd, argv in argvs.items() for label, body in broken.items()]


def work_size_cases() -> list[Case]:
    """Inputs whose valid reading is huge work: each must be refused (exit 2) at once."""
    def held():
        # the paper's schedule ends at 60 s: held, so that a long run meets the budget
        # (the refusal these cases are about) rather than the reference coverage check
        doc = base_document()
        doc["reference"]["hold_last"] = True
        return doc

    def scen(**sim):
        doc = held()
        for k, v in sim.items():
            table, key = k.split("__")
            doc[table][key] = v
        return _dumps(doc)
    two = (2,)
    return [
        Case("size-dt-1e-9", (*_SIM_BASE, "--dt", "1e-9"), base_text(), expect=two),
        Case("size-duration-1e12", (*_SIM_BASE, "--duration", "1e12"), _dumps(held()),
             expect=two),
        Case("size-scenario-duration-1e12", _SIMULATE, scen(simulation__duration=1e12),
             expect=two),
        Case("size-scenario-dt-denormal", _SIMULATE, scen(simulation__dt=5e-324), expect=two),
        Case("size-scenario-duration-huge", _SIMULATE, scen(simulation__duration=1e308),
             expect=two),
        Case("size-hold-1e-12", _SIMULATE, scen(disturbance__hold=1e-12), expect=two),
        Case("size-hold-denormal", _SIMULATE, scen(disturbance__hold=5e-324), expect=two),
        Case("size-cvodes-dt-1e-9", (*_SIM_BASE, "--dt", "1e-9", "--integrator", "cvodes"),
             base_text(), expect=two),
        Case("size-sweep-grid-1e9", ("sweep", "--scenario", "{scenario}", "--vary",
                                     "k1=1:2:1000", "--vary", "k2=1:2:1000", "--vary",
                                     "k3=1:2:1000", "--grid", "--workers", "1", "--out",
                                     "{dir}/out", "--no-plots"), base_text(), expect=two),
        Case("size-sweep-oat-1e7", ("sweep", "--scenario", "{scenario}", "--vary",
                                    "k1=1:2:10000000", "--workers", "1", "--out", "{dir}/out",
                                    "--no-plots"), base_text(), expect=two),
        Case("size-morris-1e9", (*_SENS_BASE, "--method", "morris", "--n", "1000000000"),
             base_text(), expect=two),
        Case("size-sobol-2pow40", (*_SENS_BASE, "--method", "sobol", "--n", str(2 ** 40)),
             base_text(), expect=two),
        Case("size-montecarlo-1e9", (*_MC_BASE[:3], "--n", "1000000000", *_MC_BASE[5:]),
             base_text(), expect=two),
        Case("size-sweep-workers-1e6", (*_SWEEP_BASE[:6], "1000000", *_SWEEP_BASE[7:]),
             base_text()),
        Case("size-scenario-file-64MiB", _SIMULATE,
             base_text() + b"# " + b"x" * (64 << 20) + b"\n", expect=two),
    ]

