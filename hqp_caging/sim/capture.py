"""Capture geometry: whether the floating object is inside the cage of rope and boats.

The cage is the polygon made of the rope's node polyline, from the port
attachment point (node 0) to the starboard one (node N), closed by the
*mouth*: the segment from the starboard attachment point back to the port
one, the open water between the two sterns (paper section II: caged = inside
the region closed by the rope and the two vessels).

Rule (object = disk of radius r, centre c):

* **inside** is decided for the centre by the even-odd (crossing-number) rule,
  so a rope that crosses itself (twisted formation) still gives a defined
  answer; a centre *on* the boundary (within 1e-9 m of any edge, rope or
  mouth) counts as outside;
* the object is **caged** when its centre is inside and the whole disk is on
  the inner side of the mouth: distance(c, mouth) >= r. The disk may overlap
  the rope edges (it is pressed against the rope, which holds it); a disk that
  straddles the mouth is not caged yet (it could still slip out between the
  boats).

:func:`cage_depth` turns this into one signed number [m], continuous across
the mouth: inside, distance(c, mouth) - r; outside, -(distance(c, boundary) + r).
Caged <=> depth >= 0. :class:`CaptureMonitor` adds time hysteresis: ``captured``
when the depth stays >= ``capture_depth`` for ``capture_hold_s``; ``lost``
when, after a capture, it stays below ``lost_depth`` for ``lost_hold_s``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
import numpy.typing as npt

from hqp_caging._types import FloatArray
from hqp_caging.errors import ConfigError, StateError

__all__ = [
    "BOUNDARY_EPS",
    "CaptureConfig",
    "CaptureEvent",
    "CaptureMonitor",
    "CaptureState",
    "cage_depth",
    "cage_polygon",
    "is_caged",
    "point_in_polygon",
    "segment_distances",
]

#: A centre closer than this to an edge [m] is on the boundary (counts as outside).
BOUNDARY_EPS = 1e-9


def _points(field_name: str, pts: npt.ArrayLike, min_rows: int) -> FloatArray:
    arr = np.asarray(pts, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < min_rows:
        raise StateError(field_name, arr.shape, f"expected an (n >= {min_rows}, 2) array of points")
    if not np.all(np.isfinite(arr)):
        raise StateError(field_name, "non-finite", "points must be finite")
    return arr


def _centre(c: Sequence[float]) -> tuple[float, float]:
    if len(c) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in c):
        raise StateError("centre", c, "expected a finite (x, y)")
    return float(c[0]), float(c[1])


def cage_polygon(rope_nodes: npt.ArrayLike) -> FloatArray:
    """The cage polygon: the rope nodes from port to starboard (closed by the mouth).

    Args:
        rope_nodes: (N + 1, 2) rope node positions [m], node 0 at the port
            attachment point, node N at the starboard one.

    Returns:
        The vertices (a copy); the closing edge (last -> first) is the mouth.

    Raises:
        StateError: for fewer than 3 points or non-finite values.
    """
    return _points("rope_nodes", rope_nodes, 3).copy()


def segment_distances(p: tuple[float, float], a: FloatArray, b: FloatArray) -> FloatArray:
    """Distances from point ``p`` to the segments a[k] -> b[k] [m] (vectorised)."""
    za = a[:, 0] + 1j * a[:, 1]
    dist, _ = _edge_distances(complex(p[0], p[1]), za, b[:, 0] + 1j * b[:, 1])
    return dist


def _edge_distances(
    p: complex, za: npt.NDArray[np.complex128], zb: npt.NDArray[np.complex128]
) -> tuple[FloatArray, npt.NDArray[np.complex128]]:
    """Distances from ``p`` to the edges za -> zb, and the edge vectors (complex x + i y)."""
    d = zb - za
    r = p - za
    den = d.real * d.real + d.imag * d.imag
    t = (r * d.conjugate()).real / np.where(den > 0.0, den, 1.0)
    np.clip(t, 0.0, 1.0, out=t)
    dist: FloatArray = np.abs(r - t * d)
    return dist, d


def _inside_and_distances(c: tuple[float, float], poly: FloatArray) -> tuple[bool, FloatArray]:
    """Even-odd inside test (boundary excluded) and the distances to all edges."""
    za = poly[:, 0] + 1j * poly[:, 1]
    zb = np.concatenate((za[1:], za[:1]))
    p = complex(c[0], c[1])
    dist, d = _edge_distances(p, za, zb)
    if float(dist.min()) <= BOUNDARY_EPS:
        return False, dist
    ya = za.imag
    yb = zb.imag
    crosses = (ya > p.imag) != (yb > p.imag)
    dy = np.where(crosses, d.imag, 1.0)
    xint = za.real + (p.imag - ya) * d.real / dy
    return bool(np.count_nonzero(crosses & (xint > p.real)) % 2 == 1), dist


def point_in_polygon(p: Sequence[float], polygon: npt.ArrayLike) -> bool:
    """Even-odd rule, boundary excluded: True iff ``p`` is strictly inside ``polygon``.

    Args:
        p: point (x, y) [m].
        polygon: (M, 2) vertices; the edge from the last to the first closes it.
    """
    inside, _ = _inside_and_distances(_centre(p), _points("polygon", polygon, 3))
    return inside


def cage_depth(centre: Sequence[float], radius: float, rope_nodes: npt.ArrayLike) -> float:
    """Signed depth of the object in the cage [m]; caged iff >= 0 (module docstring).

    Args:
        centre: object centre (x, y) [m].
        radius: object radius r [m] (0 for a point).
        rope_nodes: (N + 1, 2) rope nodes, port attachment first (:func:`cage_polygon`).

    Returns:
        Inside: distance from the centre to the mouth minus r. Outside (or on the
        boundary): minus (distance to the cage boundary, at least
        :data:`BOUNDARY_EPS`, plus r), so a boundary point is never caged.

    Raises:
        StateError: for a non-finite centre, a negative radius or bad nodes.
    """
    c = _centre(centre)
    if not (isinstance(radius, (int, float)) and math.isfinite(radius) and radius >= 0.0):
        raise StateError("radius", radius, "must be a finite number >= 0")
    inside, dist = _inside_and_distances(c, _points("rope_nodes", rope_nodes, 3))
    if inside:
        return float(dist[-1]) - radius
    # outside or on the boundary: strictly negative, also for a point (r = 0)
    return -(max(float(dist.min()), BOUNDARY_EPS) + radius)


def is_caged(centre: Sequence[float], radius: float, rope_nodes: npt.ArrayLike) -> bool:
    """True iff the disk is caged: centre inside and the disk past the mouth."""
    return cage_depth(centre, radius, rope_nodes) >= 0.0


class CaptureState(Enum):
    """Where the monitor stands."""

    FREE = "free"
    """Never captured yet."""
    CAPTURED = "captured"
    """Captured (and not lost since)."""
    LOST = "lost"
    """Left the cage after a capture (may be recaptured)."""


@dataclass(frozen=True)
class CaptureConfig:
    """Hysteresis of :class:`CaptureMonitor`.

    Attributes:
        capture_depth: depth at or above which the object counts as caged [m].
        capture_hold_s: how long it must stay caged to be captured [s].
        lost_depth: depth below which a captured object counts as out [m]
            (must be < capture_depth; the default -1 m: centre clearly outside).
        lost_hold_s: how long it must stay out to be lost [s].

    Raises:
        ConfigError: naming the field (``capture.<name>``) for an invalid value.
    """

    capture_depth: float = 0.0
    capture_hold_s: float = 2.0
    lost_depth: float = -1.0
    lost_hold_s: float = 3.0

    def __post_init__(self) -> None:
        for name in ("capture_depth", "lost_depth", "capture_hold_s", "lost_hold_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ConfigError(f"capture.{name}", v, "must be a finite number")
        for name in ("capture_hold_s", "lost_hold_s"):
            if getattr(self, name) < 0.0:
                raise ConfigError(f"capture.{name}", getattr(self, name), "must be >= 0 [s]")
        if not self.lost_depth < self.capture_depth:
            raise ConfigError(
                "capture.lost_depth", self.lost_depth, "must be below capture_depth (hysteresis)"
            )


@dataclass(frozen=True)
class CaptureEvent:
    """A change of :class:`CaptureState`.

    Attributes:
        t: time the hold completed (the decision) [s].
        state: the new state.
        since: time the condition started to hold [s].
        depth: depth at the decision [m].
    """

    t: float
    state: CaptureState
    since: float
    depth: float


@dataclass
class CaptureMonitor:
    """Stateful capture/lost detector with depth and time hysteresis.

    Call :meth:`update` with the time and the depth (or :meth:`update_geometry`
    with the object and the rope) at any regular rate, e.g. each mission tick.

    Attributes:
        config: thresholds.
        state: current state.
        captured: the object has been captured at least once.
        lost: the object has been lost after a capture at least once.
        t_captured: time of the first capture [s] (NaN if never).
        t_lost: time of the first loss [s] (NaN if never).
        caged: instantaneous predicate at the last update (depth >= capture_depth).
        depth: depth at the last update [m].
        events: every state change.
    """

    config: CaptureConfig = field(default_factory=CaptureConfig)
    state: CaptureState = CaptureState.FREE
    captured: bool = False
    lost: bool = False
    t_captured: float = math.nan
    t_lost: float = math.nan
    caged: bool = False
    depth: float = math.nan
    events: list[CaptureEvent] = field(default_factory=list)
    _in_since: float = math.nan
    _out_since: float = math.nan
    _t_last: float = -math.inf

    def update(self, t: float, depth: float) -> CaptureEvent | None:
        """Feed the depth [m] at time ``t`` [s]; returns the state change, if any.

        A non-finite depth (no geometry this tick) is ignored and resets the timers.

        Raises:
            StateError: if time goes backwards.
        """
        if t < self._t_last:
            raise StateError("t", t, f"time went backwards (last {self._t_last})")
        self._t_last = t
        if not math.isfinite(depth):
            self._in_since = self._out_since = math.nan
            self.caged = False
            return None
        c = self.config
        self.depth = depth
        self.caged = depth >= c.capture_depth
        if self.caged:
            if math.isnan(self._in_since):
                self._in_since = t
        else:
            self._in_since = math.nan
        if depth < c.lost_depth:
            if math.isnan(self._out_since):
                self._out_since = t
        else:
            self._out_since = math.nan
        ev: CaptureEvent | None = None
        if (
            self.state is not CaptureState.CAPTURED
            and self.caged
            and t - self._in_since >= c.capture_hold_s - 1e-9
        ):
            ev = CaptureEvent(t, CaptureState.CAPTURED, self._in_since, depth)
            if not self.captured:
                self.captured = True
                self.t_captured = t
        elif (
            self.state is CaptureState.CAPTURED
            and not math.isnan(self._out_since)
            and t - self._out_since >= c.lost_hold_s - 1e-9
        ):
            ev = CaptureEvent(t, CaptureState.LOST, self._out_since, depth)
            if not self.lost:
                self.lost = True
                self.t_lost = t
        if ev is not None:
            self.state = ev.state
            self.events.append(ev)
        return ev

    def update_geometry(
        self, t: float, centre: Sequence[float], radius: float, rope_nodes: npt.ArrayLike
    ) -> CaptureEvent | None:
        """:meth:`update` with the depth of the object in the rope (:func:`cage_depth`)."""
        return self.update(t, cage_depth(centre, radius, rope_nodes))
