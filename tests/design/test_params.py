"""Tests of :mod:`dsclab.design.params`: field order, vectors and validation."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from dsclab.design.errors import ScenarioError
from dsclab.design.params import Gains, PhysicalParams, check_number
from dsclab.symbolic import symbols as s
from dsclab.symbolic.symbols import GAINS, PHYSICAL

#: The intended pairing of PhysicalParams fields with the symbols of (2)-(5), in vector order.
PHYSICAL_PAIRS = [
    ("R", s.R), ("d", s.d), ("r", s.r), ("m_c", s.m_c), ("m_w", s.m_w),
    ("I_c", s.I_c), ("I_w", s.I_w), ("I_m", s.I_m), ("d11", s.d11), ("d22", s.d22),
    ("ra1", s.r_a1), ("ra2", s.r_a2), ("la1", s.l_a1), ("la2", s.l_a2),
    ("ke1", s.k_e1), ("ke2", s.k_e2), ("kt1", s.k_t1), ("kt2", s.k_t2),
    ("n1", s.n1), ("n2", s.n2), ("dm1", s.d_m1), ("dm2", s.d_m2),
]


def test_gains_field_order_equals_symbol_order():
    assert [f.name for f in fields(Gains)] == [sym.name for sym in GAINS]
    assert Gains.symbols() == GAINS
    assert Gains.names() == tuple(sym.name for sym in GAINS)


def test_physical_field_order_equals_symbol_order():
    assert len(fields(PhysicalParams)) == len(PHYSICAL)
    assert [f.name for f in fields(PhysicalParams)] == [name for name, _ in PHYSICAL_PAIRS]
    assert PHYSICAL == tuple(sym for _, sym in PHYSICAL_PAIRS)
    assert PhysicalParams.symbols() == PHYSICAL


@pytest.mark.parametrize("cls", [PhysicalParams, Gains])
def test_vector_follows_field_order(cls):
    params = cls.paper()
    vector = params.vector()
    assert vector.shape == (len(cls.symbols()),)
    # Values are copied, not computed: exact equality.
    np.testing.assert_array_equal(vector, [getattr(params, name) for name in cls.names()])
    assert cls.from_dict(params.to_dict()) == params
    assert list(params.to_dict()) == list(cls.names())


@pytest.mark.parametrize(("cls", "section"), [(PhysicalParams, "physical"), (Gains, "gains")])
def test_from_dict_refuses_missing_and_unknown_fields(cls, section):
    data = cls.paper().to_dict()
    first = next(iter(data))
    missing = {k: v for k, v in data.items() if k != first}
    with pytest.raises(ScenarioError, match=rf"^{section}\.{first}: .*missing"):
        cls.from_dict(missing)
    with pytest.raises(ScenarioError, match=rf"^{section}\.extra: .*unknown field"):
        cls.from_dict({**data, "extra": 1.0})


@pytest.mark.parametrize("value", [0, -1e-3, float("nan"), float("inf"), "1", True, None])
def test_replace_validates(value):
    with pytest.raises(ScenarioError, match=r"^gains\.tau2: "):
        Gains.paper().replace(tau2=value)


@pytest.mark.parametrize(("value", "kwargs", "ok"), [
    (3, {"positive": True}, True),
    (2.5, {}, True),
    (-2.5, {}, True),
    (0.0, {"nonneg": True}, True),
    (0.0, {"positive": True}, False),
    (-1e-300, {"nonneg": True}, False),
    (True, {}, False),
    ("3", {}, False),
    (None, {}, False),
    (float("nan"), {}, False),
    (float("-inf"), {}, False),
])
def test_check_number(value, kwargs, ok):
    if ok:
        result = check_number("gains.k1", value, **kwargs)
        assert type(result) is float and result == value
    else:
        with pytest.raises(ScenarioError, match=r"^gains\.k1: expected "):
            check_number("gains.k1", value, **kwargs)


def test_scenario_error_is_a_one_line_value_error():
    err = ScenarioError("gains.k1", "a positive number", -1, detail="why")
    assert isinstance(err, ValueError)
    assert err.field == "gains.k1"
    assert str(err) == "gains.k1: expected a positive number, got -1 (why)"
