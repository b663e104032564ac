"""Shortest forward paths of bounded curvature between two poses (Dubins paths).

A vehicle that only moves forward and turns with a radius of at least R goes
from one pose to another shortest along one of six *words*: three pieces,
each a left arc (L), a right arc (R) or a straight line (S), of radius R:
LSL, RSR, LSR, RSL, RLR, LRL. This module builds each word geometrically
(the circles tangent to the start and end poses, their tangent lines, and for
CCC words the middle circle tangent to both) and keeps the feasible ones.

Own implementation, not a dependency: the PyPI ``dubins`` package (the one
well-known binding) is a C extension published as a source distribution only,
last released in 2018, untyped, and it returns sampled points rather than the
segments a path follower and a clearance check need. The construction here is
about a hundred lines, typed, and returns :class:`~hqp_caging.guidance.path.Path`
segments directly; the tests check endpoints, symmetric cases of known length
and the optimality relations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from hqp_caging.errors import StateError
from hqp_caging.guidance.path import Path, Pose, Segment

__all__ = ["WORDS", "DubinsPath", "Word", "dubins_paths", "shortest_dubins"]

Word = Literal["LSL", "RSR", "LSR", "RSL", "RLR", "LRL"]
#: The six Dubins words.
WORDS: tuple[Word, ...] = ("LSL", "RSR", "LSR", "RSL", "RLR", "LRL")

_TWO_PI = 2.0 * math.pi
#: Sweeps within this of a full turn [rad] are rounding of a zero sweep.
_SWEEP_EPS = 1e-9


def _ccw(a: float) -> float:
    """``a`` wrapped to [0, 2 pi), with rounding of 2 pi taken as 0 [rad]."""
    m = a % _TWO_PI
    return 0.0 if m > _TWO_PI - _SWEEP_EPS else m


@dataclass(frozen=True)
class DubinsPath:
    """One Dubins word between two poses.

    Attributes:
        word: the word, e.g. ``"LSR"``.
        start: start pose.
        radius: turning radius R [m].
        lengths: arc lengths of the three pieces [m] (a piece may be 0).
    """

    word: Word
    start: Pose
    radius: float
    lengths: tuple[float, float, float]

    @property
    def length(self) -> float:
        """Total length [m]."""
        return sum(self.lengths)

    def segments(self) -> list[Segment]:
        """The non-empty pieces as path segments (at least one, possibly of length 0)."""
        segs: list[Segment] = []
        pose = self.start
        for letter, length in zip(self.word, self.lengths, strict=True):
            kappa = {"L": 1.0 / self.radius, "R": -1.0 / self.radius, "S": 0.0}[letter]
            if length <= 0.0:
                continue
            seg = Segment(pose, kappa, length)
            segs.append(seg)
            pose = seg.end
        return segs or [Segment(self.start, 0.0, 0.0)]

    def path(self) -> Path:
        """The word as a :class:`Path`."""
        return Path(self.segments())


def _left_center(p: Pose, r: float) -> tuple[float, float]:
    return (p.x - r * math.sin(p.heading), p.y + r * math.cos(p.heading))


def _right_center(p: Pose, r: float) -> tuple[float, float]:
    return (p.x + r * math.sin(p.heading), p.y - r * math.cos(p.heading))


def _csc(word: Word, a: Pose, b: Pose, r: float) -> DubinsPath | None:
    first, last = word[0], word[2]
    c1 = _left_center(a, r) if first == "L" else _right_center(a, r)
    c2 = _left_center(b, r) if last == "L" else _right_center(b, r)
    vx, vy = c2[0] - c1[0], c2[1] - c1[1]
    dist = math.hypot(vx, vy)
    if first == last:  # outer tangent: parallel to the centre line
        straight = dist
        phi = math.atan2(vy, vx) if dist > 1e-12 else a.heading
    else:  # inner tangent: crosses the centre line
        if dist < 2.0 * r:
            return None
        straight = math.sqrt(max(dist * dist - 4.0 * r * r, 0.0))
        offset = math.atan2(2.0 * r, straight)
        phi = math.atan2(vy, vx) + (offset if first == "L" else -offset)
    t1 = _ccw(phi - a.heading) if first == "L" else _ccw(a.heading - phi)
    t3 = _ccw(b.heading - phi) if last == "L" else _ccw(phi - b.heading)
    return DubinsPath(word, a, r, (t1 * r, straight, t3 * r))


def _ccc(word: Word, a: Pose, b: Pose, r: float) -> list[DubinsPath]:
    outer = word[0]  # RLR: outer turns right, middle left
    c1 = _left_center(a, r) if outer == "L" else _right_center(a, r)
    c3 = _left_center(b, r) if outer == "L" else _right_center(b, r)
    vx, vy = c3[0] - c1[0], c3[1] - c1[1]
    dist = math.hypot(vx, vy)
    if dist > 4.0 * r or dist < 1e-12:
        return []
    h = math.sqrt(max(4.0 * r * r - 0.25 * dist * dist, 0.0))
    mx, my = 0.5 * (c1[0] + c3[0]), 0.5 * (c1[1] + c3[1])
    nx, ny = -vy / dist, vx / dist
    out = []
    for sgn in (1.0, -1.0):
        c2 = (mx + sgn * h * nx, my + sgn * h * ny)
        a12 = math.atan2(c2[1] - c1[1], c2[0] - c1[0])
        a23 = math.atan2(c3[1] - c2[1], c3[0] - c2[0])
        if outer == "R":
            psi1, psi2 = a12 - 0.5 * math.pi, a23 + 0.5 * math.pi
            t1, t2, t3 = _ccw(a.heading - psi1), _ccw(psi2 - psi1), _ccw(psi2 - b.heading)
        else:
            psi1, psi2 = a12 + 0.5 * math.pi, a23 - 0.5 * math.pi
            t1, t2, t3 = _ccw(psi1 - a.heading), _ccw(psi1 - psi2), _ccw(b.heading - psi2)
        out.append(DubinsPath(word, a, r, (t1 * r, t2 * r, t3 * r)))
    return out


def dubins_paths(start: Pose, end: Pose, radius: float) -> list[DubinsPath]:
    """Every feasible Dubins word from ``start`` to ``end``, shortest first.

    CCC words have two geometric solutions (the middle circle on either side
    of the centre line); both are returned.

    Args:
        start: start pose.
        end: end pose.
        radius: turning radius R [m], > 0.

    Raises:
        StateError: ``radius`` is not finite and positive.
    """
    if not (math.isfinite(radius) and radius > 0.0):
        raise StateError("dubins.radius", radius, "must be finite and > 0")
    out: list[DubinsPath] = []
    for word in WORDS:
        if word[1] == "S":
            p = _csc(word, start, end, radius)
            if p is not None:
                out.append(p)
        else:
            out.extend(_ccc(word, start, end, radius))
    out.sort(key=lambda p: p.length)
    return out


def shortest_dubins(start: Pose, end: Pose, radius: float) -> DubinsPath:
    """The shortest Dubins path from ``start`` to ``end`` with turning radius ``radius`` [m].

    LSL and RSR always exist, so there is always one.
    """
    return dubins_paths(start, end, radius)[0]
