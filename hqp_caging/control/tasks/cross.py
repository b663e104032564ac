"""Cross avoidance: keep the starboard vessel on the starboard side (paper section IV-E)."""

from __future__ import annotations

import math

from hqp_caging.control.tasks.task import Row, SetTask, TaskKind
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.geometry import Vec4

__all__ = ["CrossTask"]


class CrossTask(SetTask):
    """Lateral coordinate of the starboard vessel in the formation frame [m].

    Geometric frame (paper Figure 4): origin at the port vessel, X_l along the
    reference direction ``axis`` (ENU radians; the mission passes the port
    vessel's heading, as in the paper), Y_l = X_l rotated by +90 deg, i.e. to
    the port vessel's left. In polar coordinates the starboard vessel is at
    angle theta (counter-clockwise from X_l). With e_y = (-sin axis, cos axis):

        sigma_x = e_y^T (p_s - p_p),   J_x = [-e_y^T, e_y^T]  (1 x 4)

    The frame direction is a parameter, not a function of p, so J_x is
    constant. A healthy formation has theta near -pi/2 (sigma_x near -r).
    The task is violated when sigma_x > bound (default -1 m): the starboard
    vessel is drifting into 0 < theta < pi, the half plane where the rope
    twists, and the task then drives it along -Y_l, as in the paper. The X_l
    component is left free (it spans the task's null space); near the +Y_l
    semi-axis a pure -Y_l motion would run the vessels into each other, which
    the higher-priority collision task prevents by keeping r >= 8 m, so the
    composed motion slides around the port vessel, as the paper asks.

    Args:
        axis: X_l direction [rad], ENU, counter-clockwise from east.
        bound: b [m]; violated when sigma_x > b.
        gain: lambda_c [1/s]; the paper uses 0.2.
        name: task name.
    """

    def __init__(
        self,
        axis: float,
        bound: float = -1.0,
        gain: float = 0.2,
        name: str = "cross",
    ) -> None:
        super().__init__(name, 1, TaskKind.UPPER, bound, gain)
        if not math.isfinite(axis):
            raise ConfigError(f"{name}.axis", axis, "must be a finite angle [rad]")
        self.axis = float(axis)
        ex, ey = -math.sin(self.axis), math.cos(self.axis)
        self._row: Row = (-ex, -ey, ex, ey)

    def value(self, q: Vec4) -> tuple[float]:
        """sigma_x = e_y^T (p_s - p_p) [m]."""
        r = self._row
        return (r[0] * q[0] + r[1] * q[1] + r[2] * q[2] + r[3] * q[3],)

    def rows(self, q: Vec4) -> tuple[Row]:
        """Constant row [-e_y^T, e_y^T]."""
        return (self._row,)
