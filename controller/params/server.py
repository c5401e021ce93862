"""The one parameter protocol: LIST, GET and SET over one or more parameter sources.

Every process that owns parameters answers a
:class:`~controller.transport.wire.ParamRequest` with a
:class:`~controller.transport.wire.ParamReply` the same way: the controller
(its control law's gains, then the autopilot's
:class:`~controller.autopilot.settings.FlightSettings`), the simulator (the
battery's and the ``SIM_*`` settings). The MAVLink adapter turns the replies
into PARAM_VALUE (``link.handlers.params``).

A source is anything with ``params()`` (``(name, value)`` pairs in table
order) and ``set_param(name, value)`` (the value in force afterwards;
``KeyError`` for a name it does not have, ``ValueError`` / ``TypeError`` for a
value it refuses). A control law is one already
(:class:`controller.laws.base.ControlLaw`); :class:`DataclassParams` makes one
of a frozen parameters dataclass held in an attribute.

Replies, as PX4's parameter server answers over MAVLink (an unknown name is
no parameter; a refused value leaves the value in force and says why):

=========== ================================================================
LIST        ACCEPTED, every parameter in table order (the sources' in turn)
GET name    ACCEPTED and the one parameter; UNKNOWN ``no parameter 'NAME'``
SET name v  ACCEPTED and the value in force; UNKNOWN as GET; INVALID, the
            unchanged value and why (out of bounds, not finite, not whole)
other op    UNSUPPORTED ``unknown op ...``
=========== ================================================================
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from controller.model.enums import Result
from controller.params.declare import param_table, with_param
from controller.transport.wire import ParamOp, ParamReply, ParamRequest, WireError

__all__ = ["ParamSource", "DataclassParams", "ParamServer"]


@runtime_checkable
class ParamSource(Protocol):
    """What a :class:`ParamServer` serves from."""

    def params(self) -> list[tuple[str, float]]:
        """``(name, value)`` of every parameter, in table order."""

    def set_param(self, name: str, value: float) -> float:
        """Set ``name``; return the value in force. ``KeyError``: no such name; ``ValueError``: refused."""


class DataclassParams:
    """The :func:`~controller.params.declare.param` fields of the frozen dataclass at ``holder.attribute``.

    A SET replaces the dataclass there with a new one
    (:func:`~controller.params.declare.with_param`), so whoever reads the
    attribute next sees the new value; the attribute is read again on every
    call (a holder may swap it).
    """

    def __init__(self, holder, attribute: str) -> None:
        self.holder, self.attribute = holder, attribute

    def params(self) -> list[tuple[str, float]]:
        obj = getattr(self.holder, self.attribute)
        return [(p.name, float(getattr(obj, p.field))) for p in param_table(type(obj))]

    def set_param(self, name: str, value: float) -> float:
        new = with_param(getattr(self.holder, self.attribute), name, value)
        setattr(self.holder, self.attribute, new)
        return float(getattr(new, next(p.field for p in param_table(type(new)) if p.name == name)))


class ParamServer:
    """Answers parameter requests over the parameters of ``sources``, in the order given.

    Parameters
    ----------
    *sources : ParamSource
        Each with its own names (a name is served from the first source that has it).
    """

    def __init__(self, *sources: ParamSource) -> None:
        self.sources = sources

    def params(self) -> list[tuple[str, float]]:
        """Every parameter ``(name, value)``, the sources' in turn, in table order."""
        return [p for s in self.sources for p in s.params()]

    def handle(self, req: ParamRequest) -> ParamReply:
        """The reply to ``req`` (module docstring); nothing changes unless it is ACCEPTED."""
        try:
            op = ParamOp(req.op)
        except ValueError:
            return ParamReply(Result.UNSUPPORTED, (), f"unknown op {req.op!r}")
        if op == ParamOp.LIST:
            return ParamReply(Result.ACCEPTED, tuple(self.params()))
        owner, table = None, {}
        for source in self.sources:
            rows = source.params()
            if owner is None and any(n == req.name for n, _ in rows):
                owner = source
            table.update(rows)
        if owner is None:
            return ParamReply(Result.UNKNOWN, (), f"no parameter {req.name!r}")
        if op == ParamOp.GET:
            return ParamReply(Result.ACCEPTED, ((req.name, table[req.name]),))
        try:
            now = float(owner.set_param(req.name, float(req.value)))
        except KeyError:
            return ParamReply(Result.UNKNOWN, (), f"no parameter {req.name!r}")
        except (ValueError, TypeError) as exc:
            return ParamReply(Result.INVALID, ((req.name, table[req.name]),), str(exc))
        return ParamReply(Result.ACCEPTED, ((req.name, now),))

    def answer(self, payload: bytes) -> bytes:
        """The reply payload to a request payload (a malformed one: INVALID and the decoder's reason)."""
        try:
            req = ParamRequest.decode(payload)
        except WireError as exc:
            return ParamReply(Result.INVALID, (), str(exc)).encode()
        return self.handle(req).encode()
