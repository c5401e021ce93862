"""Who is uploading: the address a mission upload comes from, so its retries answer that ground station.

The mission protocol (:class:`link.handlers.missions.MissionProtocol`) runs
one upload at a time and asks again for an item that does not come
(MISSION_REQUEST_INT on a timer). Those requests must go to the ground
station that is uploading, not to every endpoint; :class:`UploadTracker`
remembers which address started the upload in progress (the first upload
message of it that address sent) and gives the timers its answer scope.
"""

from __future__ import annotations

from link.context import Address
from link.endpoints import Scope

__all__ = ["UploadTracker", "UPLOAD_MESSAGES"]

#: The messages an upload is made of (a new upload starts with MISSION_COUNT).
UPLOAD_MESSAGES = ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM")


class UploadTracker:
    """The upload in progress and the address it comes from."""

    def __init__(self) -> None:
        self._upload: tuple[object, Address] | None = None

    def heard(self, name: str, addr: Address, upload) -> None:
        """Message ``name`` from ``addr`` was handled; ``upload`` is the protocol's upload in progress (or None)."""
        if name in UPLOAD_MESSAGES and upload is not None and (self._upload is None or self._upload[0] is not upload):
            self._upload = (upload, addr)  # its retries answer this address

    def scope(self, upload) -> Scope | None:
        """The answer scope of the protocol's timers for ``upload`` (None: no upload, or not one it saw start)."""
        if upload is None:
            self._upload = None
            return None
        return Scope(self._upload[1]) if self._upload is not None and self._upload[0] is upload else None
