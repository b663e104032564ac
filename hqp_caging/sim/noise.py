"""Seeded random streams for sensors and the environment.

Drawing one number from a numpy ``Generator`` costs about a microsecond; the
simulator draws hundreds of thousands (the IMU alone draws three per sample at
100 Hz), so :class:`NoiseStream` draws blocks and hands them out as Python
floats. Streams are seeded from a :class:`numpy.random.SeedSequence`, so each
sensor of each boat has its own independent, reproducible stream.
"""

from __future__ import annotations

import numpy as np

__all__ = ["NoiseStream", "make_rng"]


def make_rng(seed: int | np.random.SeedSequence | None) -> np.random.Generator:
    """A numpy Generator from an int seed, a SeedSequence, or fresh entropy (None)."""
    return np.random.default_rng(seed)


class NoiseStream:
    """Standard-normal and uniform draws from a seeded Generator, served from blocks.

    Args:
        rng: the generator that owns the stream.
        block: numbers drawn per refill.
    """

    __slots__ = ("_block", "_i", "_normals", "_rng", "_u", "_uniforms")

    def __init__(self, rng: np.random.Generator, block: int = 4096) -> None:
        self._rng = rng
        self._block = block
        self._normals: list[float] = []
        self._i = 0
        self._uniforms: list[float] = []
        self._u = 0

    @property
    def rng(self) -> np.random.Generator:
        """The underlying generator."""
        return self._rng

    def normal(self) -> float:
        """One standard-normal draw."""
        i = self._i
        if i >= len(self._normals):
            self._normals = self._rng.standard_normal(self._block).tolist()
            i = 0
        self._i = i + 1
        return self._normals[i]

    def normals3(self) -> tuple[float, float, float]:
        """Three standard-normal draws at once."""
        i = self._i
        buf = self._normals
        if i + 3 > len(buf):
            buf = self._normals = self._rng.standard_normal(self._block).tolist()
            i = 0
        self._i = i + 3
        return buf[i], buf[i + 1], buf[i + 2]

    def normals(self, n: int) -> list[float]:
        """``n`` standard-normal draws as a list."""
        i = self._i
        buf = self._normals
        if i + n > len(buf):
            buf = self._normals = self._rng.standard_normal(max(self._block, n)).tolist()
            i = 0
        self._i = i + n
        return buf[i : i + n]

    def uniform(self) -> float:
        """One draw uniform on [0, 1)."""
        u = self._u
        if u >= len(self._uniforms):
            self._uniforms = self._rng.random(self._block).tolist()
            u = 0
        self._u = u + 1
        return self._uniforms[u]
