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

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.errors import StateError
from hqp_caging.guidance.path import Path, Pose, Segment

__all__ = [
    "BATCH_WORDS",
    "WORDS",
    "DubinsPath",
    "Word",
    "batch_segments",
    "dubins_batch",
    "dubins_paths",
    "shortest_dubins",
]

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


#: The candidates of :func:`dubins_batch`, in order: the four CSC words, then
#: RLR and LRL with the middle circle on either side.
BATCH_WORDS: tuple[Word, ...] = ("LSL", "RSR", "LSR", "RSL", "RLR", "RLR", "LRL", "LRL")
_SIGN = {"L": 1.0, "R": -1.0, "S": 0.0}


def _ccw_array(a: FloatArray) -> FloatArray:
    m = np.mod(a, _TWO_PI)
    return np.asarray(np.where(m > _TWO_PI - _SWEEP_EPS, 0.0, m))


def dubins_batch(a: FloatArray, b: FloatArray, radius: float) -> tuple[FloatArray, FloatArray]:
    """Every Dubins word between many pose pairs at once.

    Args:
        a: start poses (m, 3): x [m], y [m], heading [rad].
        b: end poses (m, 3).
        radius: turning radius R [m], > 0.

    Returns:
        ``(lengths, curvatures)``: the pieces' lengths (m, 8, 3) [m] of the
        candidates in :data:`BATCH_WORDS` order (NaN where a word does not
        exist), and their curvatures (8, 3) [1/m]. The same construction as
        :func:`dubins_paths`, vectorised.
    """
    r = float(radius)
    ax, ay, ah = a[:, 0], a[:, 1], a[:, 2]
    bx, by, bh = b[:, 0], b[:, 1], b[:, 2]
    sa, ca, sb, cb = np.sin(ah), np.cos(ah), np.sin(bh), np.cos(bh)
    centres = {
        ("a", "L"): (ax - r * sa, ay + r * ca),
        ("a", "R"): (ax + r * sa, ay - r * ca),
        ("b", "L"): (bx - r * sb, by + r * cb),
        ("b", "R"): (bx + r * sb, by - r * cb),
    }
    m = len(a)
    out = np.full((m, 8, 3), np.nan)
    for j, word in enumerate(BATCH_WORDS[:4]):
        first, last = word[0], word[2]
        c1, c2 = centres[("a", first)], centres[("b", last)]
        vx, vy = c2[0] - c1[0], c2[1] - c1[1]
        dist = np.hypot(vx, vy)
        base = np.arctan2(vy, vx)
        if first == last:
            straight = dist
            phi = np.where(dist > 1e-12, base, ah)
            ok = np.ones(m, dtype=bool)
        else:
            ok = dist >= 2.0 * r
            straight = np.sqrt(np.maximum(dist * dist - 4.0 * r * r, 0.0))
            offset = np.arctan2(2.0 * r, straight)
            phi = base + (offset if first == "L" else -offset)
        t1 = _ccw_array(phi - ah) if first == "L" else _ccw_array(ah - phi)
        t3 = _ccw_array(bh - phi) if last == "L" else _ccw_array(phi - bh)
        piece = np.stack((t1 * r, straight, t3 * r), axis=1)
        out[:, j, :] = np.where(ok[:, None], piece, np.nan)
    for j0, outer in ((4, "R"), (6, "L")):
        c1, c3 = centres[("a", outer)], centres[("b", outer)]
        vx, vy = c3[0] - c1[0], c3[1] - c1[1]
        dist = np.hypot(vx, vy)
        ok = (dist <= 4.0 * r) & (dist >= 1e-12)
        ds = np.where(ok, dist, 1.0)
        h = np.sqrt(np.maximum(4.0 * r * r - 0.25 * dist * dist, 0.0))
        mx, my = 0.5 * (c1[0] + c3[0]), 0.5 * (c1[1] + c3[1])
        nx, ny = -vy / ds, vx / ds
        for i, sgn in enumerate((1.0, -1.0)):
            c2x, c2y = mx + sgn * h * nx, my + sgn * h * ny
            a12 = np.arctan2(c2y - c1[1], c2x - c1[0])
            a23 = np.arctan2(c3[1] - c2y, c3[0] - c2x)
            if outer == "R":
                psi1, psi2 = a12 - 0.5 * math.pi, a23 + 0.5 * math.pi
                t1, t2, t3 = _ccw_array(ah - psi1), _ccw_array(psi2 - psi1), _ccw_array(psi2 - bh)
            else:
                psi1, psi2 = a12 + 0.5 * math.pi, a23 - 0.5 * math.pi
                t1, t2, t3 = _ccw_array(psi1 - ah), _ccw_array(psi1 - psi2), _ccw_array(bh - psi2)
            piece = np.stack((t1 * r, t2 * r, t3 * r), axis=1)
            out[:, j0 + i, :] = np.where(ok[:, None], piece, np.nan)
    kappa = np.array([[_SIGN[c] / r for c in w] for w in BATCH_WORDS], dtype=np.float64)
    return out, kappa


def batch_segments(a: FloatArray, lengths: FloatArray, kappa: FloatArray) -> FloatArray:
    """The pieces of :func:`dubins_batch`'s words as segment rows (m, 8, 3, 5).

    Each row is (x0 [m], y0 [m], h0 [rad], kappa [1/m], length [m]); the
    pieces of a word chain from the start pose ``a`` (m, 3). Lengths of
    missing words are taken as 0.
    """
    m = len(a)
    lens = np.nan_to_num(lengths, nan=0.0)
    x = np.repeat(a[:, 0][:, None], 8, axis=1)
    y = np.repeat(a[:, 1][:, None], 8, axis=1)
    h = np.repeat(a[:, 2][:, None], 8, axis=1)
    rows = np.empty((m, 8, 3, 5))
    for p in range(3):
        k = np.broadcast_to(kappa[:, p][None, :], (m, 8))
        length = lens[:, :, p]
        rows[:, :, p, 0], rows[:, :, p, 1], rows[:, :, p, 2] = x, y, h
        rows[:, :, p, 3], rows[:, :, p, 4] = k, length
        straight = np.abs(k) < 1e-12
        ks = np.where(straight, 1.0, k)
        h1 = h + k * length
        x = np.where(straight, x + length * np.cos(h), x + (np.sin(h1) - np.sin(h)) / ks)
        y = np.where(straight, y + length * np.sin(h), y - (np.cos(h1) - np.cos(h)) / ks)
        h = h1
    return rows
