"""The expected-results file: its schema, safe parsing, structural comparison, the writer."""

import math
import tomllib

import pytest
import sympy as sp

from dsclab.symbolic import signals, symbols
from dsclab.symbolic.checking import REGISTRY, CheckResult, Finding, Verdict, check, identity
from dsclab.symbolic.equivalence import equivalent_conditions, equivalent_forms
from dsclab.symbolic.expected import (EXPECTED_FILE, Expected, ExpectedFileError, compare,
                                      expected_toml, formula_text, load_expected,
                                      parse_formula, record_of, write_expected)
from dsclab.verify.studies.checks import registry, run_checks

x, y, z = sp.symbols("x y z", real=True)


def _write(tmp_path, text, name="e.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# --- parsing: every malformed form is one line naming file, id and field ------------------

MALFORMED = [
    ("not toml = = 1", "not valid TOML"),
    ("eq11 = 3", "[eq11]: expected a table with a 'verdict'"),
    ("[eq11]\ncondition = 'x > 1'", "[eq11]: expected a table with a 'verdict'"),
    ("[eq11]\nverdict = 'fine'", "[eq11].verdict: expected one of"),
    ("[eq11]\nverdict = 3", "[eq11].verdict: expected one of"),
    ("[eq11]\nverdict = 'holds'\nconditon = 'x > 1'", "[eq11]: unknown key 'conditon'"),
    ("[eq11]\nverdict = 'holds'\ncondition = 3", "[eq11].condition: expected a string"),
    ("[eq11]\nverdict = 'holds'\ncondition_text = ['a']", "[eq11].condition_text: expected a"),
    ("[eq11]\nverdict = 'holds'\ncondition = 'x >'", "[eq11].condition: cannot parse"),
    ("[eq11]\nverdict = 'holds'\ncondition = '0 < x < 1'", "[eq11].condition: cannot parse"),
    ("[eq11]\nverdict = 'holds'\ncondition = 'x + 1'", "[eq11].condition: 'x + 1' is not a "
                                                       "condition"),
    ("[eq11]\nverdict = 'holds'\ncondition = 'x.__class__ > 0'", "[eq11].condition: refused"),
    ("[eq11]\nverdict = 'holds'\ncondition = 'x > 0; y'", "[eq11].condition: refused"),
    ("[eq11]\nverdict = 'holds'\ncondition = '(lambda: 1)() > 0'", "[eq11].condition: refused"),
    ("[eq11]\nverdict = 'holds'\ncondition = 'import_x > 0'", "[eq11].condition: refused"),
    ("[eq11]\nverdict = 'holds'\ncondition = 'sympify(\"x\") > 0'", "[eq11].condition: refused"),
    ("[eq11]\nverdict = 'holds'\ncondition = 'x > 0 if y else z'", "[eq11].condition: refused: "
                                                                  "the Python keyword 'if'"),
    ("[eq11]\nverdict = 'holds'\ncondition = '" + "x + " * 1200 + "x > 0'",
     "[eq11].condition: refused: longer than 4000"),
    ("[eq11]\nverdict = 'holds'\ncorrected = 'Eq(x,'", "[eq11].corrected: cannot parse"),
    ("[eq11]\nverdict = 'holds'\ncounterexample = 3", "[eq11].counterexample: expected a table"),
    ("[eq11]\nverdict = 'holds'\ncounterexample = [1.0]",
     "[eq11].counterexample: expected a table"),
    ("[eq11]\nverdict = 'holds'\ncounterexample = {x = 'a'}",
     "[eq11].counterexample.x: expected a number"),
    ("[eq11]\nverdict = 'holds'\ncounterexample = {x = true}",
     "[eq11].counterexample.x: expected a number"),
]


@pytest.mark.parametrize("text, message", MALFORMED, ids=[m for _, m in MALFORMED])
def test_a_malformed_file_is_one_line_naming_file_id_and_field(tmp_path, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(ExpectedFileError) as info:
        load_expected(path)
    err = str(info.value)
    assert message in err and str(path) in err
    assert len(err.splitlines()) == 1


def test_a_missing_file_is_an_expected_file_error(tmp_path):
    with pytest.raises(ExpectedFileError, match="cannot read"):
        load_expected(tmp_path / "absent.toml")


def test_the_file_is_read_again_when_it_changes(tmp_path):
    path = _write(tmp_path, "[a]\nverdict = 'holds'\n")
    assert load_expected(path)["a"].verdict == Verdict.HOLDS
    path.write_text("[a]\nverdict = 'refuted'\n# a longer file\n", encoding="utf-8")
    assert load_expected(path)["a"].verdict == Verdict.REFUTED


def test_formula_names_get_the_projects_symbols_or_real_symbols():
    cond = parse_formula("S11 > -S12**2*k1*v_r - 1/(k1*v_r)", where="t")
    assert cond.free_symbols == {signals.S11, signals.S12, symbols.k1, symbols.v_r}
    assert parse_formula("d_11 > 0", where="t") == sp.true   # d_11 is a positive parameter
    other = parse_formula("brand_new + 1", where="t").free_symbols.pop()
    assert other.name == "brand_new" and other.is_real
    zeta = parse_formula("zeta > gamma(2)", where="t")          # SymPy names as symbols
    assert zeta.lhs == sp.Symbol("zeta", real=True) and zeta.rhs == 1
    applied = parse_formula("f(t) + sin(t)", where="t")
    assert applied.atoms(sp.Function) and applied.has(sp.sin(symbols.t))


def test_a_signal_applied_as_a_function_parses():
    expr = parse_formula("Derivative(h1(S11, v_r), S11) + h2", where="t")
    assert expr.has(sp.Function("h1")(signals.S11, symbols.v_r)) and expr.has(signals.h2)


def test_a_long_formula_is_cut_in_the_message():
    with pytest.raises(ExpectedFileError) as info:
        parse_formula("x + " * 500 + "+", where="t")
    assert len(str(info.value)) < 300


def test_a_matrix_and_an_equation_parse():
    m = parse_formula("Matrix([[x, 1], [0, x]])", where="t")
    assert isinstance(m, sp.ImmutableMatrix) and m.shape == (2, 2)
    assert isinstance(parse_formula("Eq(h2, 1/(1 + k1*v_r*S11))", where="t"), sp.Equality)


def test_the_shipped_file_parses_and_names_only_registered_checks():
    records = load_expected(EXPECTED_FILE)
    assert set(records) == set(registry())
    assert EXPECTED_FILE.read_text(encoding="utf-8").startswith("# Expected results")


# --- equivalence ------------------------------------------------------------------------

@pytest.mark.parametrize("a, b", [
    (x > y, 2 * x > 2 * y),
    (y < x, x > y),
    (x - y > 0, -3 * x < -3 * y),
    (x >= y, y <= x),
    (sp.And(x > 0, y > 1), sp.And(y > 1, x > 0)),
    (sp.Or(x > 0, sp.And(y > 1, z < 2)), sp.Or(sp.And(2 * z < 4, y > 1), 5 * x > 0)),
    (symbols.k1 * (x - y) > 0, x > y),                   # a positive symbol as factor
    (sp.Eq(x, y), sp.Eq(2 * y, 2 * x)),
    (x**2 > 1, sp.Abs(x) > 1),                            # decided numerically
])
def test_equivalent_conditions(a, b):
    assert equivalent_conditions(a, b).equal, equivalent_conditions(a, b).how


@pytest.mark.parametrize("a, b", [
    (x > y, x >= y),                                     # the boundary differs
    (x > y, y > x),
    (x > 1, x > 2),                                      # a changed constant
    (sp.And(x > y, z > 0), sp.And(x >= y, z > 0)),       # strictness inside an And
    (sp.And(x > 0, y > 0), sp.Or(x > 0, y > 0)),
    (sp.Eq(x, 1), sp.Eq(x, 2)),                          # an equation: never by random points
    (sp.Eq(x, y), sp.Ne(x, y)),
    (x > y, x + y),                                      # not a condition
])
def test_different_conditions(a, b):
    assert not equivalent_conditions(a, b).equal


def test_a_numeric_difference_names_the_point():
    r = equivalent_conditions(x > 1, x > 2)
    assert "truth values differ" in r.how and 1 < r.point["x"] <= 2


def test_equivalent_conditions_match_symbols_by_name():
    pos = sp.Symbol("x", positive=True)
    assert equivalent_conditions(pos > 1, x > 1).equal


@pytest.mark.parametrize("a, b, equal", [
    (sp.Eq(x, y + 1), sp.Eq(x - 1, y), True),
    (sp.Eq(x, y + 1), sp.Eq(y + 1, x), True),
    (sp.Eq(x, y + 1), sp.Eq(x, y + 2), False),
    (sp.Matrix([x**2 - 1, x]), sp.Matrix([(x - 1) * (x + 1), x]), True),
    (sp.Matrix([x, x]), sp.Matrix([x, 2 * x]), False),
    (sp.Matrix([x, x]), sp.Matrix([[x, x]]), False),     # shapes
    (sp.sin(x)**2, 1 - sp.cos(x)**2, True),
    (x, sp.Eq(x, 0), False),                             # different kinds
    (sp.Tuple(x, y), sp.Tuple(x, y + 0), True),
    (x <= 2 * y, 2 * y >= x, True),
])
def test_equivalent_forms(a, b, equal):
    assert equivalent_forms(a, b).equal is equal


# --- compare ----------------------------------------------------------------------------

def _result(**kw):
    base = dict(id="d", claim="c", method="m", verdict=Verdict.HOLDS_IF, expect=None,
                evidence="e")
    return CheckResult(**{**base, **kw})


def test_compare_condition_by_formula_not_by_string():
    got = _result(condition="x > y somewhere", condition_expr=x > y)
    assert compare(Expected("d", Verdict.HOLDS_IF, condition="2*x - 2*y > 0"), got) == ()
    (d,) = compare(Expected("d", Verdict.HOLDS_IF, condition="x >= y"), got)
    assert (d.field, d.expected, d.got) == ("condition", "x >= y", "x > y")


def test_compare_formula_on_one_side_only_is_a_difference():
    got = _result(condition="x > y", condition_expr=x > y)
    (d,) = compare(Expected("d", Verdict.HOLDS_IF, condition_text="x > y"), got)
    assert d.field == "condition" and "one side" in d.note
    (d,) = compare(Expected("d", Verdict.HOLDS_IF, condition="x > y"),
                   _result(condition="x > y"))
    assert d.note == "only one side has a formula"


def test_compare_prose_when_neither_side_has_a_formula():
    got = _result(condition="k1 −  v_r ≥ 0\nalong the trajectory")
    assert compare(Expected("d", Verdict.HOLDS_IF,
                            condition_text="k1 - v_r ≥ 0 along the trajectory"), got) == ()
    (d,) = compare(Expected("d", Verdict.HOLDS_IF, condition_text="k1 ≥ 0"), got)
    assert d.field == "condition" and "text differs" in d.note
    (d,) = compare(Expected("d", Verdict.HOLDS_IF), got)
    assert d.expected == "none"


def test_compare_corrected_form():
    got = _result(verdict=Verdict.MISPRINT, corrected="Xi1 = ...",
                  corrected_expr=sp.Eq(sp.Symbol("Xi1"), x**2 - 1))
    assert compare(Expected("d", Verdict.MISPRINT, corrected="Eq(Xi1 + 1, x**2)"), got) == ()
    (d,) = compare(Expected("d", Verdict.MISPRINT, corrected="Eq(Xi1, x**2 + 1)"), got)
    assert d.field == "corrected" and "values differ" in d.note


def test_compare_verdict_and_missing_record():
    (d,) = compare(Expected("d", Verdict.HOLDS), _result(verdict=Verdict.REFUTED))
    assert (d.field, d.expected, d.got) == ("verdict", "holds", "refuted")
    (d,) = compare(None, _result())
    assert d.field == "record"


def test_compare_counterexample_numbers():
    f = identity(sp.sin(2 * x), 2 * sp.sin(x))
    got = _result(verdict=Verdict.REFUTED, counterexample=f.counterexample, refutes=f.refutes)
    cex = dict(f.counterexample)
    assert compare(Expected("d", Verdict.REFUTED, counterexample=cex), got) == ()
    near = {"x": cex["x"] * (1 + 1e-12)}                       # within rtol 1e-9
    assert compare(Expected("d", Verdict.REFUTED, counterexample=near), got) == ()
    moved = {"x": cex["x"] + 0.1}
    (d,) = compare(Expected("d", Verdict.REFUTED, counterexample=moved), got)
    assert d.field == "counterexample" and "the new counterexample refutes the claim" in d.note
    (d,) = compare(Expected("d", Verdict.REFUTED, counterexample={"y": 1.0}), got)
    assert d.field == "counterexample"
    (d,) = compare(Expected("d", Verdict.REFUTED), got)
    assert "only one side" in d.note


def test_compare_a_recorded_counterexample_that_no_longer_refutes():
    """Same numbers, but the claim changed so that the point satisfies it."""
    new_claim = identity(sp.sin(2 * x), 2 * sp.sin(x) * sp.cos(x))
    got = _result(verdict=Verdict.REFUTED, counterexample={"x": 0.5}, refutes=new_claim.refutes)
    (d,) = compare(Expected("d", Verdict.REFUTED, counterexample={"x": 0.5}), got)
    assert d.note == "the recorded counterexample no longer refutes the claim"


# --- a registered demo check, through run_checks -----------------------------------------

CLAIM = {"rhs": 2 * sp.sin(x)}


@pytest.fixture
def demo_check():
    @check("demo-cex", claim="sin 2x = the rhs", method="identity", order=0)
    def check_demo_cex(*, rhs=None):
        f = identity(sp.sin(2 * x), CLAIM["rhs"] if rhs is None else rhs)
        return Finding(f.verdict, f.evidence, counterexample={"x": 0.5}, refutes=f.refutes)
    try:
        yield "demo-cex"
    finally:
        REGISTRY.pop("demo-cex", None)
        CLAIM["rhs"] = 2 * sp.sin(x)


def test_a_changed_claim_under_the_same_verdict_and_numbers_is_caught(tmp_path, demo_check):
    path = _write(tmp_path, "[demo-cex]\nverdict = 'refuted'\n\n[demo-cex.counterexample]\n"
                            "x = 0.5\n")
    assert run_checks(only=[demo_check], expected=path).ok
    # still false (so still "refuted" with the same recorded numbers), but true at x = 0.5
    CLAIM["rhs"] = 2 * sp.sin(x) * sp.cos(x) + (x - sp.Rational(1, 2)) / 1000
    report = run_checks(only=[demo_check], expected=path)
    assert report.results[0].verdict == Verdict.REFUTED
    assert not report.ok
    (d,) = report.differences[demo_check]
    assert d.note == "the recorded counterexample no longer refutes the claim"
    assert "no longer refutes" in report.to_table() and "demo-cex" in report.to_table()


# --- the writer -------------------------------------------------------------------------

def test_writer_escapes_strings_and_round_trips_floats(tmp_path):
    nasty = 'a "quote", a \\ backslash, a tab\there, a newline\nand \x01, ünïcode ≥ −'
    cex = {"x": 0.1, "d(eps/zeta)/dsigma4": -4.003000000000001e+16, "tiny": 5e-324,
           "third": 1 / 3, "neg zero": -0.0, "with.dot": 1e300}
    rec = Expected("odd id", Verdict.REFUTED, condition="x > 1/3", counterexample=cex,
                   condition_text=nasty, corrected_text="\u2028line sep")
    text = expected_toml([rec])
    data = tomllib.loads(text)
    back = data["odd id"]
    assert back["condition_text"] == nasty and back["corrected_text"] == "\u2028line sep"
    assert all(math.copysign(1, back["counterexample"][k]) == math.copysign(1, v)
               and back["counterexample"][k] == v for k, v in cex.items())
    assert "\\u0009" in text and "ünïcode" in text
    assert "[\"odd id\".counterexample]" in text and '"d(eps/zeta)/dsigma4" = ' in text
    nonfinite = expected_toml([Expected("n", Verdict.REFUTED,
                                        counterexample={"a": math.inf, "b": -math.inf,
                                                        "c": math.nan})])
    vals = tomllib.loads(nonfinite)["n"]["counterexample"]
    assert vals["a"] == math.inf and vals["b"] == -math.inf and math.isnan(vals["c"])


def test_write_read_compare_is_no_difference(tmp_path):
    f = identity(sp.sin(2 * x), 2 * sp.sin(x))
    results = [
        _result(id="a-1", condition="x > y (prose)", condition_expr=sp.And(x > y, z <= 1)),
        _result(id="b", verdict=Verdict.MISPRINT, corrected="M = ...",
                corrected_expr=sp.Eq(sp.Matrix([[sp.Symbol("M11"), 1]]), sp.Matrix([[x, 1]]))),
        _result(id="c", verdict=Verdict.REFUTED, counterexample=f.counterexample,
                refutes=f.refutes),
        _result(id="d", condition="prose only, with \"quotes\""),
    ]
    path = tmp_path / "w.toml"
    assert write_expected(path, results) == ()
    records = load_expected(path)
    assert all(compare(records[r.id], r) == () for r in results)
    assert records["a-1"].condition_expr == sp.And(x > y, z <= 1)   # real symbols, by name
    assert "\n" not in records["b"].corrected == formula_text(results[1].corrected_expr)
    assert record_of(results[3]).condition is None


def test_the_writer_reproduces_real_checks(tmp_path):
    report = run_checks(only=["eq11", "eq14-h2", "remark4"])
    path = tmp_path / "w.toml"
    assert write_expected(path, report.results) == ()
    assert run_checks(only=["eq11", "eq14-h2", "remark4"], expected=path).ok


def test_readme_findings_table_agrees_with_the_expected_file():
    """README's table of findings lists exactly the checks whose recorded verdict is not
    'holds', each with that verdict, and its check count is the registry's."""
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    head = re.search(r"What the (\d+) checks find \(everything else holds\):", readme)
    assert head and int(head.group(1)) == len(registry())
    rows = re.findall(r"^\| `([\w-]+)` \| (holds if|refuted|misprint|numeric only|holds) \|",
                      readme[head.end():head.end() + 8000], re.M)
    records = load_expected()
    want = {cid: rec.verdict.value for cid, rec in records.items() if rec.verdict.value != "holds"}
    assert dict(rows) == want

