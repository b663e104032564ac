"""The low-level velocity loop as the plant sees it: a protocol, not a class.

The simulator (:class:`hqp_caging.sim.simulation.Simulation`) and the boats'
vehicle simulator run whatever object satisfies :class:`VelocityLoop`; the
project's own implementation is
:class:`hqp_caging.control.lowlevel.LowLevelController`. The plant never builds
one itself: it is handed a :data:`LoopFactory`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from hqp_caging.interfaces.actuation import ActuatorCommand
from hqp_caging.interfaces.estimate import StateEstimate
from hqp_caging.interfaces.hull import VesselParams

__all__ = ["LoopFactory", "VelocityLoop"]


class VelocityLoop(Protocol):
    """Turns a world-frame velocity command into actuator commands at the control rate."""

    @property
    def columns(self) -> tuple[str, ...]:
        """Names of the values in :attr:`telemetry` (the first is ``"t"``)."""
        ...

    @property
    def telemetry(self) -> tuple[float, ...]:
        """The loop's last recorded row (matches :attr:`columns`)."""
        ...

    def set_command(self, t: float, vx: float, vy: float) -> bool:
        """Take the velocity command (vx, vy) [m/s] (ENU) at ``t`` [s]; False if rejected."""
        ...

    def set_feedforward(self, surge_force: float, yaw_moment: float) -> bool:
        """Hold a measured external load (e.g. a rope load cell) for compensation.

        Args:
            surge_force: external force along the body x axis [N].
            yaw_moment: external yaw moment [N m], counter-clockwise positive.

        Returns:
            False if rejected (non-finite).
        """
        ...

    def update(self, t: float, estimate: StateEstimate) -> ActuatorCommand:
        """One control period at ``t`` [s] from the vessel's ``estimate``."""
        ...


#: Builds one vessel's loop from its hull parameters and a name (for logs).
LoopFactory = Callable[[VesselParams, str], VelocityLoop]
