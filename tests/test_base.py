"""The gains/parameter mechanism shared by every controller."""

import math
from dataclasses import dataclass

import pytest

from controller.params import param, param_table, with_param


@dataclass(frozen=True)
class _Gains:
    k: float = param(1.0, "T_K", 0.0, 10.0, "1/s", "a gain")
    w: float = param(20.0, "T_W", 1.0, 100.0, "rad/s")
    note: str = "not a parameter"


def test_param_table_lists_fields_in_order():
    assert [s.name for s in param_table(_Gains)] == ["T_K", "T_W"]


def test_with_param_sets_a_copy():
    g = _Gains()
    g2 = with_param(g, "T_W", 30.0)
    assert g2.w == 30.0 and g.w == 20.0


@pytest.mark.parametrize("value", [math.nan, math.inf, -1.0, 11.0])
def test_bad_values_refused(value):
    with pytest.raises(ValueError):
        with_param(_Gains(), "T_K", value)


def test_unknown_name_refused():
    with pytest.raises(KeyError):
        with_param(_Gains(), "NOPE", 1.0)


def test_long_names_refused_at_definition():
    with pytest.raises(ValueError):
        param(1.0, "A_VERY_LONG_PARAMETER", 0, 1)
