"""controller.params.server: one parameter protocol for the controller, the simulator and the tests' stub."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from controller.autopilot.manager import Autopilot
from controller.model.enums import Result
from controller.params import DataclassParams, ParamServer, ParamSource, param
from controller.scenario import load_scenario, make_controller
from controller.transport import wire
from controller.transport.wire import ParamOp, ParamRequest
from sitl.physics.battery import BatterySettings


@dataclass(frozen=True)
class _A:
    k: float = param(1.0, "T_K", 0.0, 10.0, "1/s", "a gain")
    n: float = param(2.0, "T_N", 1.0, 5.0, "", "a choice", integer=True)


@dataclass(frozen=True)
class _B:
    w: float = param(20.0, "T_W", 1.0, 100.0, "rad/s", "another")


class _Holder:
    def __init__(self) -> None:
        self.a, self.b = _A(), _B()


def _server():
    h = _Holder()
    return h, ParamServer(DataclassParams(h, "a"), DataclassParams(h, "b"))


def test_list_gives_every_source_in_turn_in_table_order():
    _, s = _server()
    r = s.handle(ParamRequest(ParamOp.LIST))
    assert (r.result, r.params, r.text) == (Result.ACCEPTED, (("T_K", 1.0), ("T_N", 2.0), ("T_W", 20.0)), "")


def test_get_and_set_reach_the_source_that_has_the_name():
    h, s = _server()
    assert s.handle(ParamRequest(ParamOp.GET, "T_W")).params == (("T_W", 20.0),)
    r = s.handle(ParamRequest(ParamOp.SET, "T_W", 42.5))
    assert (r.result, r.params) == (Result.ACCEPTED, (("T_W", 42.5),))
    assert h.b == _B(42.5) and h.a == _A()  # the holder's attribute replaced, the other source untouched


@pytest.mark.parametrize("name,value,why", [("T_K", 11.0, "outside [0.0, 10.0] 1/s"), ("T_N", 2.5, "not a whole number"),
                                            ("T_K", math.inf, "not finite")])
def test_a_refused_value_changes_nothing_and_says_why(name, value, why):
    h, s = _server()
    r = s.handle(ParamRequest(ParamOp.SET, name, value))
    assert r.result == Result.INVALID and r.params == ((name, dict(s.params())[name]),) and why in r.text
    assert (h.a, h.b) == (_A(), _B())


def test_unknown_names_ops_and_payloads():
    _, s = _server()
    for op in (ParamOp.GET, ParamOp.SET):
        r = s.handle(ParamRequest(op, "NOPE", 1.0))
        assert (r.result, r.params, r.text) == (Result.UNKNOWN, (), "no parameter 'NOPE'")
    assert s.handle(ParamRequest(9, "T_K")).result == Result.UNSUPPORTED
    back = wire.ParamReply.decode(s.answer(b"VT\x04\x0c\x07"))  # a ParamRequest cut short
    assert back.result == Result.INVALID and back.params == () and "ParamRequest" in back.text
    ok = wire.ParamReply.decode(s.answer(ParamRequest(ParamOp.GET, "T_N").encode()))
    assert ok.params == (("T_N", 2.0),)


def test_the_autopilot_serves_its_law_then_its_settings_through_it():
    sc = load_scenario("paper")
    ap = Autopilot(make_controller(sc, "wang_su_repaired", 0), sc.nominal(0))
    assert isinstance(ap.controller, ParamSource)  # a control law is a source as it stands
    names = [n for n, _ in ap.handle_param(ParamRequest(ParamOp.LIST)).params]
    assert names[0].startswith("WS_") and "MPC_XY_CRUISE" in names and "GF_ACTION" in names
    r = ap.handle_param(ParamRequest(ParamOp.SET, "MPC_XY_CRUISE", 7.5))
    assert r.params == (("MPC_XY_CRUISE", 7.5),) and ap.settings.cruise_speed == 7.5
    r = ap.handle_param(ParamRequest(ParamOp.SET, "WS_K2", 4.0))
    assert r.params == (("WS_K2", 4.0),) and ap.controller.gains.k2 == 4.0
    assert ap.handle_param(ParamRequest(ParamOp.SET, "MPC_XY_CRUISE", 99.0)).result == Result.INVALID
    assert ap.settings.cruise_speed == 7.5


def test_the_simulators_battery_settings_are_served_the_same_way():
    class Pack:
        settings = BatterySettings()

    pack = Pack()
    s = ParamServer(DataclassParams(pack, "settings"))
    names = [n for n, _ in s.params()]
    assert names[0] == "BAT1_N_CELLS" and "SIM_BAT_DRAIN" in names
    assert s.handle(ParamRequest(ParamOp.SET, "SIM_BAT_DRAIN", 120.0)).params == (("SIM_BAT_DRAIN", 120.0),)
    assert pack.settings.drain_s == 120.0
