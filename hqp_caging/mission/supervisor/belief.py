"""What the supervisor reads at a tick (:class:`Belief`) and what it returns (:class:`Plan`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hqp_caging._types import FloatArray, fast_init
from hqp_caging.control.merger import Role, VelocityLimits
from hqp_caging.control.tasks import Task
from hqp_caging.interfaces.phase import Phase

__all__ = ["Belief", "Plan", "Role", "VesselInfo"]


@fast_init
@dataclass(frozen=True)
class VesselInfo:
    """What is known of one vessel.

    Attributes:
        position: (x, y) [m], local frame.
        velocity: (vx, vy) [m/s] over ground.
        heading: yaw [rad], ENU.
        phase: its supervisor phase (for the peer, as last reported).
        ready: its estimator has data (INIT done on its side).
        age_s: age of the information [s] (0 for the own estimate).
        attempt: its capture attempt (recaptures increase it).
    """

    position: tuple[float, float]
    velocity: tuple[float, float]
    heading: float
    phase: Phase = Phase.INIT
    ready: bool = True
    age_s: float = 0.0
    attempt: int = 0

    def invalid_field(self, name: str) -> str | None:
        """``name.field`` of the first non-finite number of this record, or None."""
        isfinite = math.isfinite
        if not all(map(isfinite, self.position)):
            return f"{name}.position"
        if not all(map(isfinite, self.velocity)):
            return f"{name}.velocity"
        if not isfinite(self.heading):
            return f"{name}.heading"
        if not isfinite(self.age_s):
            return f"{name}.age_s"
        return None


@fast_init
@dataclass(frozen=True)
class Belief:
    """A vessel's view of the world at one merger tick.

    Attributes:
        t: time [s].
        own: own estimate (``ready`` False while the estimator is stale).
        peer: last message from the peer, or None if none has arrived yet.
        peer_silent_s: time since the last peer message [s] (inf if never).
        target: target position [m]: its initial position, or its tracked reports.
        caged: the active target's report (None for a passive target).
        target_velocity: the target's estimated velocity over ground [m/s]
            (zero for a passive target).
        target_std_m: standard deviation of ``target`` along its most
            uncertain direction [m] (zero for a passive target).
    """

    t: float
    own: VesselInfo
    peer: VesselInfo | None
    peer_silent_s: float
    target: tuple[float, float]
    caged: bool | None = None
    target_velocity: tuple[float, float] = (0.0, 0.0)
    target_std_m: float = 0.0

    def invalid_field(self) -> str | None:
        """The name of the first unusable number of this belief, or None if all are usable.

        Every number must be finite, except ``peer_silent_s``, which may be
        +inf (no message yet) but not NaN or negative infinity.
        """
        isfinite = math.isfinite
        own, peer = self.own, self.peer
        try:
            (ox, oy), (ovx, ovy) = own.position, own.velocity
            (tx, ty), (tvx, tvy) = self.target, self.target_velocity
            if peer is None:
                peer_ok = True
            else:
                (px, py), (pvx, pvy) = peer.position, peer.velocity
                peer_ok = (
                    isfinite(px)
                    and isfinite(py)
                    and isfinite(pvx)
                    and isfinite(pvy)
                    and isfinite(peer.heading)
                    and isfinite(peer.age_s)
                )
            if (
                # every number finite (the usual case), checked in one expression
                isfinite(self.t)
                and isfinite(ox)
                and isfinite(oy)
                and isfinite(ovx)
                and isfinite(ovy)
                and isfinite(own.heading)
                and isfinite(own.age_s)
                and isfinite(tx)
                and isfinite(ty)
                and isfinite(tvx)
                and isfinite(tvy)
                and not math.isnan(self.peer_silent_s)
                and self.peer_silent_s != -math.inf
                and peer_ok
            ):
                return None
        except (TypeError, ValueError):  # not two numbers each: field by field
            pass
        return self._first_invalid()

    def _first_invalid(self) -> str | None:
        """:meth:`invalid_field` field by field."""
        if not math.isfinite(self.t):
            return "t"
        bad = self.own.invalid_field("own")
        if bad is None and self.peer is not None:
            bad = self.peer.invalid_field("peer")
        if bad is not None:
            return bad
        if math.isnan(self.peer_silent_s) or self.peer_silent_s == -math.inf:
            return "peer_silent_s"
        if not all(map(math.isfinite, self.target)):
            return "target"
        if not all(map(math.isfinite, self.target_velocity)):
            return "target_velocity"
        return None


@fast_init
@dataclass(frozen=True)
class Plan:
    """What the merger runs for this tick.

    Attributes:
        phase: current phase.
        tasks: priority list, highest first (empty when ``override`` is set).
        limits: hard limits for HQP (NSB uses the speed bound).
        p: stacked positions [p_port, p_starboard] of this vessel's belief [m].
        override: a direct own-velocity command [m/s] that bypasses the merger
            (INIT, RELEASE, DONE and an invalid belief: zero; HOLD: return to
            the hold point; RELEASE with an object: open the formation).
        reason: why the phase changed at this tick (empty if it did not), or
            why the belief was not used.
        barycenter_goal: desired barycenter [m] (for logs and figures).
        orientation_goal: desired formation angle [rad] (for logs and figures).
    """

    phase: Phase
    tasks: tuple[Task, ...]
    limits: VelocityLimits
    p: FloatArray
    override: tuple[float, float] | None = None
    reason: str = ""
    barycenter_goal: tuple[float, float] = (math.nan, math.nan)
    orientation_goal: float = math.nan
