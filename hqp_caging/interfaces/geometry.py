"""Planar geometry of the two-boat formation.

Frames and conventions (used everywhere inside the library):

* local frame: x east, y north, metres (ENU, z up);
* angles: radians, counter-clockwise from the x (east) axis, wrapped to (-pi, pi];
* stacked positions: ``p = [x_port, y_port, x_starboard, y_starboard]`` in R^4 [m],
  stacked velocities likewise ``v = [vx_p, vy_p, vx_s, vy_s]`` [m/s].

Compass headings (degrees clockwise from north) appear only at the boundaries
(scenario files, logs, MAVLink) and are converted with :func:`compass_deg_to_yaw`
and :func:`yaw_to_compass_deg`.
"""

from __future__ import annotations

import math

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.errors import StateError

__all__ = [
    "PORT",
    "SEPARATION_EPS",
    "STARBOARD",
    "Separation",
    "Vec4",
    "as_vec4",
    "compass_deg_to_yaw",
    "formation_angle",
    "separation",
    "unit",
    "validate_positions",
    "wrap_angle",
    "yaw_to_compass_deg",
]

#: Slice of the stacked vector that belongs to the port vessel.
PORT = slice(0, 2)
#: Slice of the stacked vector that belongs to the starboard vessel.
STARBOARD = slice(2, 4)

#: Below this separation [m] the direction port -> starboard is undefined.
SEPARATION_EPS = 1e-9

#: Stacked positions as plain floats (x_p, y_p, x_s, y_s) [m].
Vec4 = tuple[float, float, float, float]


def wrap_angle(angle: float) -> float:
    """Wrap an angle to (-pi, pi].

    Args:
        angle: angle [rad].

    Returns:
        The equivalent angle in (-pi, pi] [rad].
    """
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def compass_deg_to_yaw(heading_deg: float) -> float:
    """Convert a compass heading (deg, clockwise from north) to an ENU yaw (rad, CCW from east)."""
    return wrap_angle(math.radians(90.0 - heading_deg))


def yaw_to_compass_deg(yaw: float) -> float:
    """Convert an ENU yaw (rad, CCW from east) to a compass heading in [0, 360) deg."""
    return (90.0 - math.degrees(yaw)) % 360.0


def unit(angle: float) -> FloatArray:
    """Unit vector of an ENU angle [rad]."""
    return np.array([math.cos(angle), math.sin(angle)])


def validate_positions(p: FloatArray, field: str = "p") -> FloatArray:
    """Check that ``p`` is a finite vector of four coordinates.

    Args:
        p: stacked positions [m].
        field: name used in the error message.

    Returns:
        ``p`` as a float64 array of shape (4,).

    Raises:
        StateError: if the shape is wrong or a coordinate is NaN or infinite.
    """
    arr = np.asarray(p, dtype=np.float64)
    if arr.shape != (4,):
        raise StateError(field, p, "expected 4 coordinates [x_p, y_p, x_s, y_s]")
    if not np.all(np.isfinite(arr)):
        raise StateError(field, p, "coordinates must be finite")
    return arr


def as_vec4(p: object, field: str = "p") -> Vec4:
    """Validate stacked positions and return them as four floats.

    Args:
        p: a sequence or array of 4 coordinates [m].
        field: name used in the error message.

    Raises:
        StateError: if ``p`` is not 4 finite numbers.
    """
    if type(p) is np.ndarray and p.shape == (4,) and p.dtype.kind == "f":
        x0, x1, x2, x3 = p.tolist()  # the same floats as float() of each entry
    else:
        try:
            x0, x1, x2, x3 = (float(c) for c in p)  # type: ignore[attr-defined]
        except (TypeError, ValueError) as exc:
            raise StateError(field, p, "expected 4 coordinates [x_p, y_p, x_s, y_s]") from exc
    if not (math.isfinite(x0) and math.isfinite(x1) and math.isfinite(x2) and math.isfinite(x3)):
        raise StateError(field, p, "coordinates must be finite")
    return (x0, x1, x2, x3)


class Separation:
    """Vector from the port to the starboard vessel and its derived quantities.

    Attributes:
        d: p_s - p_p [m].
        r: |d| [m].
        direction: d / r, or ``fallback`` when r is below :data:`SEPARATION_EPS`.
        degenerate: True when the vessels are on top of each other.
    """

    __slots__ = ("d", "degenerate", "direction", "r")

    def __init__(self, p: FloatArray, fallback: FloatArray | None = None) -> None:
        self.d: FloatArray = p[2:4] - p[0:2]
        self.r: float = math.hypot(float(self.d[0]), float(self.d[1]))
        self.degenerate: bool = self.r < SEPARATION_EPS
        if self.degenerate:
            self.direction: FloatArray = (
                np.array([1.0, 0.0]) if fallback is None else np.asarray(fallback, float)
            )
        else:
            self.direction = self.d / self.r


def separation(p: FloatArray, fallback: FloatArray | None = None) -> Separation:
    """Return the port -> starboard :class:`Separation` of stacked positions ``p`` [m]."""
    return Separation(p, fallback)


def formation_angle(p: FloatArray) -> float:
    """Advancing direction of the formation, atan2(d_y, d_x) + pi/2 (paper eq. 9) [rad].

    The port vessel is on the left of the advancing direction and the starboard
    vessel on its right. Returns pi/2 when the vessels coincide.
    """
    d = p[2:4] - p[0:2]
    return wrap_angle(math.atan2(float(d[1]), float(d[0])) + math.pi / 2.0)
