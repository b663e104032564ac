"""One vessel's state estimate: what every layer above the sensors consumes.

Frames: local x east / y north [m], yaw ``psi`` counter-clockwise from east
[rad] (ENU), velocities over ground [m/s].
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["ESTIMATE_COLUMNS", "StateEstimate"]


class StateEstimate(NamedTuple):
    """One vessel's estimated state.

    Attributes:
        t: time of the estimate [s].
        x: east position [m].
        y: north position [m].
        psi: yaw [rad], ENU, wrapped to (-pi, pi].
        vx: east velocity over ground [m/s].
        vy: north velocity over ground [m/s].
        r: yaw rate [rad/s].
        position_age: time since the last GPS fix used was measured [s] (inf if none).
        heading_age: time since the last compass reading used was measured [s] (inf if none).
        stale: True if either age exceeds its timeout.
    """

    t: float
    x: float
    y: float
    psi: float
    vx: float
    vy: float
    r: float
    position_age: float
    heading_age: float
    stale: bool

    def row(self) -> tuple[float, ...]:
        """The estimate as a row of floats (stale as 0/1).

        A :class:`StateEstimate` is itself a tuple of numbers and can be recorded
        as it is (``stale`` becomes 0/1 in the array).
        """
        return (
            self.t,
            self.x,
            self.y,
            self.psi,
            self.vx,
            self.vy,
            self.r,
            self.position_age,
            self.heading_age,
            1.0 if self.stale else 0.0,
        )


#: Column names of :meth:`StateEstimate.row`.
ESTIMATE_COLUMNS = (
    "t",
    "x",
    "y",
    "psi",
    "vx",
    "vy",
    "r",
    "position_age",
    "heading_age",
    "stale",
)
