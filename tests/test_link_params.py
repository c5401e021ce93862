"""link.handlers.params over real UDP, served from the (stub) controller's table."""

from __future__ import annotations

import math

import pytest
from link_harness import LinkRig
from pymavlink.dialects.v20 import common as M


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    r = LinkRig(tmp_path_factory.mktemp("params"), stub=True)
    yield r
    r.close()


def test_list_gives_every_parameter_as_real32_with_index_and_count(rig):
    vals = rig.gcs.param_list()
    assert [(v.param_id, v.param_index, v.param_count) for v in vals] == [  # the controller's, then the simulator's
        ("WS_K1", 0, 4), ("WS_K2", 1, 4), ("ESO_W0", 2, 4), ("SIM_BAT_DRAIN", 3, 4)]
    assert all(v.param_type == M.MAV_PARAM_TYPE_REAL32 for v in vals)


def test_read_by_name_and_by_index(rig):
    v = rig.gcs.param_get("ESO_W0")
    assert v.param_id == "ESO_W0" and v.param_index == 2
    assert rig.gcs.param_get(1).param_id == "WS_K2"
    assert rig.gcs.param_get("NO_SUCH", timeout=1.0, retries=0) is None  # the protocol's answer to an unknown name


def test_set_takes_effect_in_the_controller_and_keeps_decimals(rig):
    v = rig.gcs.param_set("WS_K1", 0.1)
    assert v.param_id == "WS_K1" and v.param_value == pytest.approx(0.1) and v.param_index == 0
    assert rig.stub.param("WS_K1") == 0.1  # exactly 0.1, not float32's 0.10000000149


@pytest.mark.parametrize("value", [50.0, -1.0, math.nan, math.inf])
def test_bad_value_is_refused_with_the_unchanged_value_and_a_statustext(rig, value):
    before = rig.stub.param("WS_K2")
    n = len(rig.gcs.seen.statustext)
    v = rig.gcs.param_set("WS_K2", value, retries=0)
    assert v is not None and v.param_value == before
    assert not rig.gcs.collect(1.0, "PARAM_VALUE")  # one answer, the unchanged value
    assert any("WS_K2" in t and "refused" in t for t in list(rig.gcs.seen.statustext)[n:])
    assert rig.stub.param("WS_K2") == before


def test_unknown_name_set_is_refused_with_a_statustext(rig):
    n = len(rig.gcs.seen.statustext)
    assert rig.gcs.param_set("NOPE", 1.0, timeout=1.0, retries=0) is None  # no PARAM_VALUE for an unknown name
    assert any("NOPE" in t for t in list(rig.gcs.seen.statustext)[n:])


def test_a_simulator_parameter_is_set_where_it_lives_even_before_any_list(tmp_path):
    r = LinkRig(tmp_path, stub=True)
    try:
        v = r.gcs.param_set("SIM_BAT_DRAIN", 60.0)  # MAVSDK sets without listing first
        assert v is not None and v.param_value == 60.0 and r.stub.param("SIM_BAT_DRAIN") == 60.0
        assert r.gcs.param_get("SIM_BAT_DRAIN").param_value == 60.0
        v = r.gcs.param_set("SIM_BAT_DRAIN", -5.0, retries=0)  # out of bounds: refused by the simulator
        assert v is not None and v.param_value == 60.0
    finally:
        r.close()

