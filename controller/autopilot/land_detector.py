"""PX4's land detector for this vehicle: landed, lift-off and touchdown, on simulated time.

PX4's multicopter land detector (``MulticopterLandDetector``) says *landed*
when the vehicle has had ground contact with no vertical motion and low
thrust for ``LNDMC_TRIG_TIME``, and *not landed* once it climbs away. Its
``landed`` drives two things this module serves: the commander's auto-disarm
(``COM_DISARM_LAND`` after a touchdown, ``COM_DISARM_PRFLT`` after arming
without taking off) and, in every flying mode, the end of the flight: a
vehicle that has touched down in Hold, a go-to, an orbit or a takeoff cut
short is idle on the ground, never pressed into it with its motors spinning.

The ground contact here is the simulator's (``on_ground`` of the state
message: the plant's ground reaction), which is what PX4's "ground contact"
stage infers from vertical speed. PX4 counts that contact only with low
thrust or a commanded descent, so a vehicle pressed onto the ground while
it is told to climb (a takeoff after a hop on arming, a climb from a dip) is
never *landed*. Here contact counts unless the reference climbs with the
thrust above ``LNDMC_LOW_T_THR`` of the hover thrust; a touchdown is counted
contact held for ``LNDMC_TRIG_TIME`` (departure, one line: a reference at
rest on the ground counts too, since the law, unlike PX4's position
controller, does not lower its thrust on contact by itself). Lift-off is the
first step without contact.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

__all__ = ["LandDetector", "LandEvent"]


class LandEvent(enum.Enum):
    LIFTOFF = "liftoff"
    TOUCHDOWN = "touchdown"


@dataclass
class LandDetector:
    """``landed`` as PX4's land detector keeps it (module docstring); :meth:`update` once per control period."""

    landed: bool = True
    contact_since: float | None = None  # s, simulated: counted ground contact without a break since then
    taken_off: bool = False  # airborne at least once since arming (PX4's _have_taken_off_since_arming)

    def on_arm(self) -> None:
        self.taken_off = False

    def update(self, t: float, on_ground: bool, trigger_s: float, climbing: bool = False) -> LandEvent | None:
        """The contact of the step at ``t``; the event it makes, if any.

        ``climbing``: the vehicle is told to climb with more than low thrust, so its contact does not count
        (module docstring); it neither lifts off nor touches down on that step.
        """
        if on_ground and climbing:
            self.contact_since = None
            return None
        if not on_ground:
            self.contact_since = None
            if self.landed:
                self.landed = False
                self.taken_off = True
                return LandEvent.LIFTOFF
            return None
        if self.contact_since is None:
            self.contact_since = t
        if not self.landed and t - self.contact_since >= trigger_s - 1e-9:
            self.landed = True
            return LandEvent.TOUCHDOWN
        return None

    @property
    def maybe_landed(self) -> bool:
        """Counted ground contact now (PX4 lets a disarm through on ``landed or maybe_landed``)."""
        return self.landed or self.contact_since is not None
