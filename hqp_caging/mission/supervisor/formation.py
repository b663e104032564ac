"""The formation as one vessel sees it at a tick, and the geometric judgements on it.

:func:`observe` turns a :class:`~hqp_caging.mission.supervisor.belief.Belief`
into a :class:`Tick`: the stacked positions, the headings, the barycenter and
the port -> starboard vector ``d`` with its length and the formation's
advancing direction, computed once per tick. The judgements (is the object
inside the rope's U, out of its reach, passed between the vessels; is the
goal behind; are the vessels crossed) are pure functions of a tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hqp_caging._types import FloatArray, fast_init
from hqp_caging.interfaces.geometry import Vec4, wrap_angle
from hqp_caging.mission.supervisor.belief import Belief
from hqp_caging.mission.supervisor.setup import SupervisorSetup

__all__ = [
    "DEGENERATE_M",
    "Tick",
    "cage_margin",
    "cross_value",
    "escape_margin",
    "goal_behind",
    "observe",
    "passed_between",
    "stack",
    "twisted",
]

#: Below this separation of the vessels [m] the formation has no direction.
DEGENERATE_M = 1e-6


@fast_init
@dataclass(frozen=True)
class Tick:
    """One belief and the formation's geometry derived from it.

    Attributes:
        b: the belief.
        p: stacked positions [p_port, p_starboard] [m] (the peer's report
            extrapolated along its velocity over its age).
        headings: (port, starboard) yaw [rad].
        bary: the barycenter [m].
        d: p_starboard - p_port [m].
        r: |d| [m].
        axis: the formation's advancing direction, d rotated by +90 deg [rad].
        q: ``p`` as four floats [m].
    """

    b: Belief
    p: FloatArray
    headings: tuple[float, float]
    bary: tuple[float, float]
    d: tuple[float, float]
    r: float
    axis: float
    q: Vec4

    @property
    def t(self) -> float:
        """Time of the belief [s]."""
        return self.b.t

    @property
    def target(self) -> tuple[float, float]:
        """The target's position in the belief [m]."""
        return self.b.target


def stack(b: Belief, setup: SupervisorSetup) -> tuple[FloatArray, tuple[float, float]]:
    """Stacked positions [p_port, p_starboard] [m] and (port, starboard) headings [rad] of ``b``.

    The peer's report is extrapolated along its velocity over its age (at
    most ``peer_extrapolation_max_s``); without a peer, the own state stands
    for it. Never raises on non-finite numbers.
    """
    q, headings = _stacked(b, setup)
    return np.array(q), headings


def _stacked(b: Belief, setup: SupervisorSetup) -> tuple[Vec4, tuple[float, float]]:
    """:func:`stack` with the positions as four floats [m] and headings [rad]."""
    own = b.own.position
    peer = b.peer.position if b.peer is not None else own
    if b.peer is not None and b.peer.age_s > 0.0:  # extrapolate the peer's report
        age = min(b.peer.age_s, setup.tuning.peer_extrapolation_max_s)
        peer = (peer[0] + b.peer.velocity[0] * age, peer[1] + b.peer.velocity[1] * age)
    peer_heading = b.peer.heading if b.peer is not None else b.own.heading
    if setup.is_port:
        q = (float(own[0]), float(own[1]), float(peer[0]), float(peer[1]))
        return q, (b.own.heading, peer_heading)
    q = (float(peer[0]), float(peer[1]), float(own[0]), float(own[1]))
    return q, (peer_heading, b.own.heading)


def observe(b: Belief, setup: SupervisorSetup) -> Tick:
    """The tick of belief ``b`` (finite) on the vessel of ``setup``."""
    q, headings = _stacked(b, setup)
    x0, y0, x1, y1 = q
    dx, dy = x1 - x0, y1 - y0
    return Tick(
        b=b,
        p=np.array(q),
        headings=headings,
        bary=(0.5 * (x0 + x1), 0.5 * (y0 + y1)),
        d=(dx, dy),
        r=float(np.hypot(dx, dy)),
        axis=wrap_angle(math.atan2(dy, dx) + math.pi / 2.0),
        q=q,
    )


def twisted(
    p: FloatArray | Vec4, port_heading: float, starboard_heading: float, margin: float
) -> bool:
    """True when each vessel sees the other on the wrong side of its own heading.

    The rope is attached at the sterns: it twists when the starboard vessel
    is on the port vessel's left *and* the port vessel is on the starboard
    vessel's right, both by more than ``margin`` [m]. A single vessel turning
    around (one heading reversed) is not a twist.
    """
    return cross_value(p, port_heading) > margin and cross_value(p, starboard_heading) > margin


def cross_value(p: FloatArray | Vec4, port_heading: float) -> float:
    """Lateral coordinate of the starboard vessel in the port vessel's frame [m].

    Negative when the starboard vessel is on the port's right (healthy), positive
    when it is on the port's left (crossed, the rope twists). Same quantity as
    the :class:`~hqp_caging.control.tasks.CrossTask` value.
    """
    ex, ey = -math.sin(port_heading), math.cos(port_heading)
    return float(ex * (p[2] - p[0]) + ey * (p[3] - p[1]))


def _frame(k: Tick, target: tuple[float, float]) -> tuple[float, float]:
    """``target`` - barycenter along the advancing direction and along d [m] (r > 0)."""
    ux, uy = k.d[0] / k.r, k.d[1] / k.r
    ax, ay = -uy, ux  # advancing direction: d rotated by +90 deg
    rx = target[0] - k.bary[0]
    ry = target[1] - k.bary[1]
    return rx * ax + ry * ay, rx * ux + ry * uy


def cage_margin(k: Tick, target: tuple[float, float], front_m: float, depth_m: float) -> float:
    """How far inside the rope's U the object (its report) is, by the vessels' judgement [m].

    The vessels do not see the rope: the U is taken as the region behind the
    line joining them, ``front_m`` to ``depth_m`` deep [m] (the report lags the
    towed object), within their lateral span. Positive inside, negative
    outside (the distance to the nearest side); -inf when the vessels coincide.
    """
    if k.r < DEGENERATE_M:
        return -math.inf
    along, lateral = _frame(k, target)
    return min(-front_m - along, along + depth_m, 0.5 * k.r - abs(lateral))


def passed_between(k: Tick, target: tuple[float, float], depth_m: float, inset_m: float) -> bool:
    """True when the target lies behind the line joining the vessels, between them.

    With the formation advancing along a (normal to d = p_s - p_p), the
    target has passed between the boats when it is at most ``depth_m`` [m]
    behind the barycenter along a and its offset along d is within r/2 -
    ``inset_m`` [m]: the object is inside the rope's U even if the barycenter
    never came close to it (which, with a strong current, can leave the
    formation circling it).
    """
    if k.r < DEGENERATE_M:
        return False
    along, lateral = _frame(k, target)
    return -depth_m < along < 0.0 and abs(lateral) < 0.5 * k.r - inset_m


def escape_margin(
    k: Tick, target: tuple[float, float], rope_length_m: float, stern_offset_m: float
) -> float:
    """How far the object (its report) is out of the rope's reach [m]; positive outside.

    The object can leave the cage only across the segment joining the sterns
    (``stern_offset_m`` [m] behind each vessel's position; it cannot pass
    through the rope), and a caged object lies within the ellipse whose foci
    are the sterns and whose major axis is the rope length (the rope runs
    from one stern around the object to the other). The margin is the larger
    of the object's distance in front of the stern line and its distance
    outside that ellipse (half the excess of the focal sum). Unlike
    :func:`cage_margin` it does not assume the U stays within the vessels'
    span, which it does not in turns, when the bight swings outward.
    """
    p, headings, off = k.q, k.headings, stern_offset_m
    spx = p[0] - off * math.cos(headings[0])
    spy = p[1] - off * math.sin(headings[0])
    ssx = p[2] - off * math.cos(headings[1])
    ssy = p[3] - off * math.sin(headings[1])
    dx, dy = ssx - spx, ssy - spy
    r = math.hypot(dx, dy)
    front = -math.inf
    if r > DEGENERATE_M:
        ax, ay = -dy / r, dx / r  # advancing direction: port -> starboard rotated +90 deg
        front = (target[0] - 0.5 * (spx + ssx)) * ax + (target[1] - 0.5 * (spy + ssy)) * ay
    focal = math.hypot(target[0] - spx, target[1] - spy) + math.hypot(
        target[0] - ssx, target[1] - ssy
    )
    return max(front, 0.5 * (focal - rope_length_m))


def goal_behind(k: Tick, goal: tuple[float, float], point: tuple[float, float]) -> bool:
    """True when ``goal`` is behind ``point`` along the formation's advancing direction."""
    ax, ay = -k.d[1], k.d[0]  # advancing direction (unnormalised)
    return (goal[0] - point[0]) * ax + (goal[1] - point[1]) * ay < 0.0
