"""Static circular obstacle avoidance for both vessels (the paper's future work)."""

from __future__ import annotations

import math

from hqp_caging.control.tasks.task import Row, SetTask, TaskKind
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.geometry import SEPARATION_EPS, Vec4

__all__ = ["ObstacleTask"]


class ObstacleTask(SetTask):
    """Distance of each vessel from a circular obstacle's centre, kept >= radius + margin.

    sigma = [|p_p - c|, |p_s - c|] [m] (2 rows, one per vessel); Jacobian rows
    [u_p^T, 0] and [0, u_s^T] with u_i = (p_i - c)/|p_i - c| (2 x 4). A vessel
    exactly at the centre uses u = (1, 0). Each row is violated when its
    vessel is closer than ``radius + margin``; its velocity target is
    ``lambda (radius + margin - |p_i - c|)`` [m/s].

    Args:
        center: obstacle centre c (x, y) [m].
        radius: obstacle radius [m], > 0.
        margin: clearance kept from the obstacle's edge [m], >= 0.
        gain: lambda [1/s].
        name: task name; default ``"obstacle X Y"`` with the centre's
            coordinates [m] (``%g``), so that the tasks of different obstacles
            in one priority list have different names.
    """

    #: lambda [1/s] when none is given.
    DEFAULT_GAIN = 1.0

    def __init__(
        self,
        center: object,
        radius: float,
        margin: float = 2.0,
        gain: float = DEFAULT_GAIN,
        name: str | None = None,
    ) -> None:
        field = "obstacle" if name is None else name
        try:
            cx, cy = (float(c) for c in center)  # type: ignore[attr-defined]
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{field}.center", center, "must be two numbers [m]") from exc
        if not (math.isfinite(cx) and math.isfinite(cy)):
            raise ConfigError(f"{field}.center", center, "must be finite")
        if not (math.isfinite(radius) and radius > 0.0):
            raise ConfigError(f"{field}.radius", radius, "must be a finite number > 0 [m]")
        if not (math.isfinite(margin) and margin >= 0.0):
            raise ConfigError(f"{field}.margin", margin, "must be a finite number >= 0 [m]")
        super().__init__(
            f"obstacle {cx:g} {cy:g}" if name is None else name,
            2,
            TaskKind.LOWER,
            radius + margin,
            gain,
        )
        self.center = (cx, cy)
        self.radius = float(radius)
        self.margin = float(margin)

    def value(self, q: Vec4) -> tuple[float, float]:
        """Distances of port and starboard from the centre [m]."""
        cx, cy = self.center
        return (math.hypot(q[0] - cx, q[1] - cy), math.hypot(q[2] - cx, q[3] - cy))

    def rows(self, q: Vec4) -> tuple[Row, Row]:
        """Block-diagonal unit rows (2 x 4)."""
        cx, cy = self.center
        out: list[Row] = []
        for i in (0, 2):
            dx, dy = q[i] - cx, q[i + 1] - cy
            d = math.hypot(dx, dy)
            ux, uy = (dx / d, dy / d) if d > SEPARATION_EPS else (1.0, 0.0)
            out.append((ux, uy, 0.0, 0.0) if i == 0 else (0.0, 0.0, ux, uy))
        return (out[0], out[1])
