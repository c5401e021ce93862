"""Seeded noise for the simulator: one numpy ``Generator`` per stream, drawn ahead into buffers.

Every random number of a simulation (each sensor's noise and the wind's
turbulence) comes from one ``--seed``: a ``numpy.random.SeedSequence`` is
spawned into one child per stream, in the fixed order of :data:`STREAMS`, so
the same seed gives the same numbers bit for bit, and a stream added at the
end leaves the others as they were.

The kernels that run each step (numba) read standard normals from a
``(len(STREAMS), size)`` buffer, row ``i`` filled from stream ``i``, and
advance that row's cursor. Passing a ``Generator`` into a kernel costs about
30 us a call (measured), drawing ahead costs nothing per step: the kernel
reports when a row is nearly used up and :meth:`NoiseBank.refill` draws the
next block for that row only. The numbers a stream gives are therefore the
same whatever the control period; only where a block ends depends on it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["STREAMS", "NoiseBank", "N_IMU", "N_MAG", "N_BARO", "N_GPS", "N_WIND"]

STREAMS = ("imu", "mag", "baro", "gps", "wind")
N_IMU, N_MAG, N_BARO, N_GPS, N_WIND = range(len(STREAMS))


class NoiseBank:
    """Buffers of standard normals, one row per stream, with their cursors.

    Parameters
    ----------
    seed : int
        The simulation's one seed (``--seed``).
    size : int
        Normals drawn ahead per stream.
    margin : int
        A row whose cursor passes ``size - margin`` is refilled (at least the
        most one control period draws).
    """

    def __init__(self, seed: int = 0, size: int = 16384, margin: int = 1024) -> None:
        seed = int(seed)
        if seed < 0:
            raise ValueError(f"seed {seed}: must not be negative")
        if not 0 < margin < size:
            raise ValueError("0 < margin < size")
        self.seed = seed
        self.size = int(size)
        self.margin = int(margin)
        children = np.random.SeedSequence(seed).spawn(len(STREAMS))
        self.generators = [np.random.Generator(np.random.PCG64(c)) for c in children]
        self.buf = np.empty((len(STREAMS), self.size))
        self.cursor = np.zeros(len(STREAMS), dtype=np.int64)
        for i in range(len(STREAMS)):
            self._fill(i)

    def generator(self, stream: str) -> np.random.Generator:
        """The stream's generator, for draws made once (a turn-on bias) rather than each step."""
        return self.generators[STREAMS.index(stream)]

    def _fill(self, i: int) -> None:
        self.generators[i].standard_normal(out=self.buf[i])
        self.cursor[i] = 0

    def refill(self) -> None:
        """Draw a new block for every row past its margin (call when a kernel says so)."""
        limit = self.size - self.margin
        for i in range(len(STREAMS)):
            if self.cursor[i] > limit:
                self._fill(i)

    @property
    def limit(self) -> int:
        """The cursor position past which a kernel asks for :meth:`refill`."""
        return self.size - self.margin
