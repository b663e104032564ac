"""What a low-level controller sends to one hull's actuators."""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["STOP", "ActuatorCommand"]


class ActuatorCommand(NamedTuple):
    """What the low-level controller sends to one hull.

    Attributes:
        port: normalised motor command of the port thruster, in [-1, 1] [-].
        starboard: normalised motor command of the starboard thruster, in [-1, 1] [-].
        rudder: rudder angle command [rad], > 0 turns the bow to port.
    """

    port: float
    starboard: float
    rudder: float


#: All actuators off, rudder centred.
STOP = ActuatorCommand(0.0, 0.0, 0.0)
