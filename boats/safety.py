"""On-board safety monitor: autopilot link, GPS fix, geofence.

:class:`SafetyMonitor` is checked at every iteration of the node's loop. It
trips, once and for good (latched: a person decides what happens next), when

* the autopilot link is lost: no message for ``link_timeout_s`` of vehicle
  time (measured on the wall clock times the observed clock rate, since the
  vehicle clock stops with the link);
* the GPS fix is lost (no 3D fix) for longer than ``gps_loss_s``; shorter
  dropouts ride on the autopilot's dead reckoning;
* the boat leaves the geofence: a circle (``fence_radius_m`` about
  ``fence_center``, local frame) and/or a polygon of (lat, lon) vertices.

A trip returns a :class:`SafetyEvent` with its reason; the node then
commands a stop (zero velocity, HOLD, disarm), logs the reason, flags the
stop to the peer, and ends its mission.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field, model_validator

from boats.driver import Health
from hqp_caging.interfaces.estimate import StateEstimate
from hqp_caging.interfaces.geodesy import GeoOrigin

__all__ = ["SafetyConfig", "SafetyEvent", "SafetyMonitor", "inside_polygon"]

log = logging.getLogger(__name__)


class SafetyConfig(BaseModel):
    """Safety limits (TOML table ``[safety]`` of the boat configuration).

    Attributes:
        link_timeout_s: autopilot silent for this long -> stop [s, vehicle time].
        gps_loss_s: no 3D fix for this long -> stop [s].
        fence_radius_m: circular fence radius [m] about ``fence_center`` (0: none).
        fence_center: centre of the circle, local (x east, y north) [m].
        fence_polygon: fence vertices as (lat, lon) [deg] (empty: none).
        stop_linger_s: after a stop, keep commanding it and telling the peer
            for this long before the node ends [s].
    """

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

    link_timeout_s: float = Field(default=2.0, gt=0.0)
    gps_loss_s: float = Field(default=3.0, gt=0.0)
    fence_radius_m: float = Field(default=300.0, ge=0.0)
    fence_center: tuple[float, float] = (0.0, 0.0)
    fence_polygon: tuple[tuple[float, float], ...] = ()
    stop_linger_s: float = Field(default=5.0, ge=0.0)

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
        kind: ``"autopilot link lost"``, ``"GPS fix lost"`` or ``"geofence"``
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
            self.tripped = event
            log.error("safety stop at t=%.1f s: %s", t, event.reason)
        return event

    def _evaluate(self, t: float, health: Health, est: StateEstimate) -> SafetyEvent | None:
        c = self.config
        if health.link_age_s > c.link_timeout_s:
            return SafetyEvent(
                t, "autopilot link lost", f"no message for {health.link_age_s:.1f} s"
            )
        if health.gps_lost_s > c.gps_loss_s:
            return SafetyEvent(t, "GPS fix lost", f"no 3D fix for {health.gps_lost_s:.1f} s")
        if math.isfinite(est.x) and math.isfinite(est.y):
            if c.fence_radius_m > 0.0:
                d = math.hypot(est.x - c.fence_center[0], est.y - c.fence_center[1])
                if d > c.fence_radius_m:
                    return SafetyEvent(
                        t,
                        "geofence",
                        f"{d:.1f} m from the fence centre, radius {c.fence_radius_m:g} m",
                    )
            if self._polygon and not inside_polygon(est.x, est.y, self._polygon):
                return SafetyEvent(
                    t, "geofence", f"outside the fence polygon at ({est.x:.1f}, {est.y:.1f}) m"
                )
        return None
