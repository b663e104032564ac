"""One vessel's supervisor configuration: what does not change during a mission."""

from __future__ import annotations

from dataclasses import dataclass, field

from hqp_caging.control.merger import Role, SpeedModel, VelocityLimits
from hqp_caging.errors import ConfigError, require_finite, require_positive
from hqp_caging.interfaces.hull import STERN_ATTACHMENT
from hqp_caging.interfaces.rope_line import ROPE_LINE
from hqp_caging.mission.config import GainConfig, SupervisorConfig, SupervisorTuning

__all__ = ["SupervisorSetup"]


@dataclass(frozen=True)
class SupervisorSetup:
    """The fixed part of one vessel's supervisor.

    Attributes:
        role: ``"port"`` or ``"starboard"``.
        goal: designated position [m].
        config: the state machine's thresholds (the scenario's ``[supervisor]``).
        gains: task gains (the scenario's ``[gains]``).
        tuning: thresholds of the judgements (no scenario sets them).
        v_max: speed bound [m/s].
        polygon_sides: K of the speed polygon (HQP).
        speed_model: ``"polygon"`` or ``"cone"``.
        caging: a rope and an object: capture is judged and the object steered
            to the goal (else the barycenter is delivered).
        rope_length_m: rope length [m].
        stern_offset_m: distance of the rope's attachment behind each vessel's
            position [m] (stern).

    Raises:
        ConfigError: an unknown role, a non-finite goal, a rope length or
            stern offset out of range (the speed limits are checked by
            :class:`~hqp_caging.control.merger.VelocityLimits`).
    """

    role: Role
    goal: tuple[float, float]
    config: SupervisorConfig = field(default=SupervisorConfig())
    gains: GainConfig = field(default=GainConfig())
    tuning: SupervisorTuning = field(default=SupervisorTuning())
    v_max: float = VelocityLimits.v_max
    polygon_sides: int = VelocityLimits.polygon_sides
    speed_model: SpeedModel = VelocityLimits.speed_model
    caging: bool = False
    rope_length_m: float = ROPE_LINE.length_m
    stern_offset_m: float = -STERN_ATTACHMENT[0]

    def __post_init__(self) -> None:
        if self.role not in ("port", "starboard"):
            raise ConfigError("role", self.role, "must be 'port' or 'starboard'")
        require_finite("goal.x", self.goal[0])
        require_finite("goal.y", self.goal[1])
        require_positive("rope_length_m", self.rope_length_m)
        require_finite("stern_offset_m", self.stern_offset_m)
        VelocityLimits(self.v_max, self.polygon_sides, self.speed_model)

    @property
    def is_port(self) -> bool:
        """Whether this supervisor runs on the port vessel."""
        return self.role == "port"
