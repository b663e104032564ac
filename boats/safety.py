"""On-board safety: the monitor (autopilot link, GPS fix, geofence) and the command gate.

:class:`SafetyMonitor` is checked at every iteration of the node's loop. It
trips, once and for good (latched: a person decides what happens next), when

* the autopilot link is lost: no message for ``link_timeout_s`` of vehicle
  time (measured on the wall clock times the observed clock rate, since the
  vehicle clock stops with the link);
* the GPS fix is lost: the last GPS sample with a 3D fix is older than
  ``gps_loss_s``, whatever other telemetry arrives; shorter dropouts ride on
  the autopilot's dead reckoning;
* the boat leaves the geofence: a circle (``fence_radius_m`` about
  ``fence_center``, local frame) and/or a polygon of (lat, lon) vertices;
* the node reports a fault (:meth:`SafetyMonitor.trip`): a non-finite command,
  an exception in a layer, a peer never heard within ``peer_wait_s``.

A trip returns a :class:`SafetyEvent` with its reason; the node then
commands a stop (zero velocity, HOLD, disarm), logs the reason, flags the
stop to the peer, and ends its mission.

:class:`CommandGate` sits between the merger and the driver: a non-finite
velocity is a safety event (the node stops), a speed above ``v_max`` is
clamped to it, and a velocity that would carry the boat out of the fence
within ``fence_lookahead_s`` is refused (zero instead); clamps and refusals
are counted and reported at WARNING at most once per second.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field, model_validator

from boats.driver import Health
from boats.rejects import RejectLog
from hqp_caging.interfaces.estimate import StateEstimate
from hqp_caging.interfaces.geodesy import GeoOrigin

__all__ = ["CommandGate", "SafetyConfig", "SafetyEvent", "SafetyMonitor", "inside_polygon"]

log = logging.getLogger(__name__)


class SafetyConfig(BaseModel):
    """Safety limits (TOML table ``[safety]`` of the boat configuration).

    Attributes:
        link_timeout_s: autopilot silent for this long -> stop [s, vehicle time].
        gps_loss_s: the last 3D-fix GPS sample older than this -> stop [s].
        fence_radius_m: circular fence radius [m] about ``fence_center`` (0: none).
        fence_center: centre of the circle, local (x east, y north) [m].
        fence_polygon: fence vertices as (lat, lon) [deg] (empty: none).
        fence_lookahead_s: a velocity command that would put the boat outside the
            fence within this time is refused [s] (0: only once outside).
        stop_linger_s: after a stop, keep commanding it and telling the peer
            for this long before the node ends [s].
        peer_wait_s: armed and no message from the peer for this long since the
            start -> stop and disarm [s, vehicle time].
    """

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

    link_timeout_s: float = Field(default=2.0, gt=0.0)
    gps_loss_s: float = Field(default=3.0, gt=0.0)
    fence_radius_m: float = Field(default=300.0, ge=0.0)
    fence_center: tuple[float, float] = (0.0, 0.0)
    fence_polygon: tuple[tuple[float, float], ...] = ()
    fence_lookahead_s: float = Field(default=2.0, ge=0.0)
    stop_linger_s: float = Field(default=5.0, ge=0.0)
    peer_wait_s: float = Field(default=60.0, gt=0.0)

    @model_validator(mode="after")
    def _polygon(self) -> SafetyConfig:
        if self.fence_polygon and len(self.fence_polygon) < 3:
            raise ValueError("fence_polygon needs at least 3 (lat, lon) vertices")
        return self


@dataclass(frozen=True)
class SafetyEvent:
    """A safety trip.

    Attributes:
        t: node time [s].
        kind: ``"autopilot link lost"``, ``"GPS fix lost"``, ``"geofence"``,
            ``"invalid command"``, ``"node fault"`` or ``"peer never heard"``
            (the peer-link stop codes of :data:`boats.link.STOP_CODES`).
        detail: measured values.
    """

    t: float
    kind: str
    detail: str

    @property
    def reason(self) -> str:
        """One line: kind and detail."""
        return f"{self.kind}: {self.detail}"


def inside_polygon(x: float, y: float, vertices: list[tuple[float, float]]) -> bool:
    """Whether (x, y) is inside the polygon (even-odd rule; planar, any units)."""
    inside = False
    n = len(vertices)
    for i in range(n):
        x1, y1 = vertices[i]
        x2, y2 = vertices[(i + 1) % n]
        if (y1 > y) != (y2 > y):
            x_cross = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if x < x_cross:
                inside = not inside
    return inside


class SafetyMonitor:
    """Checks the link, the GPS fix and the fence (see the module docstring).

    Args:
        config: limits.
        origin: local frame origin (for the polygon fence).
    """

    def __init__(self, config: SafetyConfig, origin: GeoOrigin) -> None:
        self.config = config
        self.origin = origin
        self._polygon = [origin.to_local(lat, lon) for lat, lon in config.fence_polygon]
        self.tripped: SafetyEvent | None = None

    def check(self, t: float, health: Health, est: StateEstimate) -> SafetyEvent | None:
        """Check at node time ``t`` [s]; returns the event the first time it trips, else None."""
        if self.tripped is not None:
            return None
        event = self._evaluate(t, health, est)
        if event is not None:
            self.trip(event)
        return event

    def trip(self, event: SafetyEvent) -> bool:
        """Latch ``event`` (a fault found elsewhere); False if already tripped."""
        if self.tripped is not None:
            return False
        self.tripped = event
        log.error("safety stop at t=%.1f s: %s", event.t, event.reason)
        return True

    def outside_fence(self, x: float, y: float) -> str:
        """Why the local point (x, y) [m] is outside the fence ("" if inside)."""
        c = self.config
        if c.fence_radius_m > 0.0:
            d = math.hypot(x - c.fence_center[0], y - c.fence_center[1])
            if d > c.fence_radius_m:
                return f"{d:.1f} m from the fence centre, radius {c.fence_radius_m:g} m"
        if self._polygon and not inside_polygon(x, y, self._polygon):
            return f"outside the fence polygon at ({x:.1f}, {y:.1f}) m"
        return ""

    def _evaluate(self, t: float, health: Health, est: StateEstimate) -> SafetyEvent | None:
        c = self.config
        if health.link_age_s > c.link_timeout_s:
            return SafetyEvent(
                t, "autopilot link lost", f"no message for {health.link_age_s:.1f} s"
            )
        if health.gps_lost_s > c.gps_loss_s:
            return SafetyEvent(t, "GPS fix lost", f"no 3D fix for {health.gps_lost_s:.1f} s")
        if math.isfinite(est.x) and math.isfinite(est.y):
            why = self.outside_fence(est.x, est.y)
            if why:
                return SafetyEvent(t, "geofence", why)
        return None


class CommandGate:
    """Checks every velocity command between the merger and the driver (module docstring).

    Args:
        v_max: largest speed sent [m/s] (the scenario's ``controller.v_max``).
        monitor: the safety monitor (its fence).
        lookahead_s: fence look-ahead [s].
    """

    def __init__(self, v_max: float, monitor: SafetyMonitor, lookahead_s: float) -> None:
        self.v_max = v_max
        self.monitor = monitor
        self.lookahead_s = lookahead_s
        self.events = RejectLog("command gate", log)

    def check(
        self, t: float, est: StateEstimate, vx: float, vy: float
    ) -> tuple[float, float, SafetyEvent | None]:
        """The command to send for the merger's ``(vx, vy)`` [m/s] at node time ``t`` [s].

        Returns:
            (vx, vy, event): the gated velocity, and a :class:`SafetyEvent` when
            the command was non-finite (the velocity is then zero).
        """
        if not (math.isfinite(vx) and math.isfinite(vy)):
            self.events.count("non_finite")
            self.events.report()
            return 0.0, 0.0, SafetyEvent(t, "invalid command", f"velocity ({vx!r}, {vy!r})")
        speed = math.hypot(vx, vy)
        if speed > self.v_max * (1.0 + 1e-6):
            self.events.count("clamped")
            k = self.v_max / speed
            vx, vy = vx * k, vy * k
        if (
            (vx != 0.0 or vy != 0.0)
            and math.isfinite(est.x)
            and math.isfinite(est.y)
            and self.monitor.outside_fence(
                est.x + vx * self.lookahead_s, est.y + vy * self.lookahead_s
            )
        ):
            self.events.count("outside_fence")
            vx = vy = 0.0
        self.events.report()
        return vx, vy, None

    @property
    def counts(self) -> dict[str, int]:
        """Events so far by kind (``non_finite``, ``clamped``, ``outside_fence``)."""
        return dict(self.events.totals)
