"""Conversions at the MAVLink boundary: geodetic/NED <-> the project's local ENU frame.

MAVLink (and ArduPilot) speak WGS-84 latitude/longitude in 1e-7 degrees
(``degE7``), velocities in the NED frame (x north, y east, z down) in cm/s or
m/s, and yaw in radians clockwise from north (NED), yaw rate positive
clockwise seen from above. Inside the project everything is local ENU: x east,
y north [m], yaw psi counter-clockwise from east [rad], yaw rate r > 0 to port
(counter-clockwise). These functions are the only place where the two meet.

Rover flight-mode numbers (ArduPilot ``Rover/mode.h``) are here too.
"""

from __future__ import annotations

import math

from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.geometry import wrap_angle

__all__ = [
    "ROVER_MODES",
    "ROVER_MODE_NAMES",
    "deg_to_e7",
    "e7_to_deg",
    "enu_to_ned_velocity",
    "enu_yaw_to_ned",
    "ned_to_enu_velocity",
    "ned_yaw_to_enu",
    "rover_mode_number",
]

#: ArduPilot Rover custom modes (HEARTBEAT.custom_mode).
ROVER_MODES: dict[str, int] = {
    "MANUAL": 0,
    "ACRO": 1,
    "STEERING": 3,
    "HOLD": 4,
    "LOITER": 5,
    "FOLLOW": 6,
    "SIMPLE": 7,
    "DOCK": 8,
    "CIRCLE": 9,
    "AUTO": 10,
    "RTL": 11,
    "SMART_RTL": 12,
    "GUIDED": 15,
    "INITIALISING": 16,
}
#: Mode number -> name.
ROVER_MODE_NAMES: dict[int, str] = {v: k for k, v in ROVER_MODES.items()}


def rover_mode_number(name: str) -> int:
    """The custom-mode number of a Rover mode name.

    Raises:
        ConfigError: for an unknown name.
    """
    try:
        return ROVER_MODES[name.upper()]
    except KeyError:
        known = ", ".join(ROVER_MODES)
        raise ConfigError("mode", name, f"unknown Rover mode; known: {known}") from None


def deg_to_e7(deg: float) -> int:
    """Degrees -> MAVLink integer 1e-7 degrees (rounded; about 1.1 cm of latitude)."""
    return round(deg * 1e7)


def e7_to_deg(e7: int) -> float:
    """MAVLink integer 1e-7 degrees -> degrees."""
    return e7 * 1e-7


def ned_to_enu_velocity(v_north: float, v_east: float) -> tuple[float, float]:
    """NED horizontal velocity (north, east) -> ENU (vx east, vy north) [m/s]."""
    return v_east, v_north


def enu_to_ned_velocity(vx: float, vy: float) -> tuple[float, float]:
    """ENU horizontal velocity (vx east, vy north) -> NED (north, east) [m/s]."""
    return vy, vx


def ned_yaw_to_enu(yaw_ned: float) -> float:
    """NED yaw (clockwise from north) [rad] -> ENU yaw (CCW from east) [rad], wrapped."""
    return wrap_angle(math.pi / 2.0 - yaw_ned)


def enu_yaw_to_ned(psi: float) -> float:
    """ENU yaw (CCW from east) [rad] -> NED yaw (clockwise from north) [rad] in (-pi, pi]."""
    return wrap_angle(math.pi / 2.0 - psi)
