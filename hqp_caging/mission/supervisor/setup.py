"""One vessel's supervisor configuration: what does not change during a mission."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

from hqp_caging.control.merger import Role, VelocityLimits
from hqp_caging.control.tasks import BoundaryTask
from hqp_caging.errors import ConfigError, require_finite, require_positive
from hqp_caging.guidance import Boundary, Circle, GuidanceConfig
from hqp_caging.interfaces.hull import STERN_ATTACHMENT
from hqp_caging.interfaces.rope_line import ROPE_LINE
from hqp_caging.mission.config import GainConfig, SupervisorConfig, SupervisorTuning

__all__ = ["GuidanceMode", "GuidanceSetup", "SupervisorSetup"]

#: ``"point"``: the barycenter task aims at a point (the target, the goal);
#: ``"planned"``: it follows a planned flyable path (:mod:`hqp_caging.guidance`).
GuidanceMode = Literal["point", "planned"]


@dataclass(frozen=True)
class GuidanceSetup:
    """How the moving phases are guided, and what the planner keeps clear of.

    Attributes:
        mode: ``"point"`` or ``"planned"``.
        config: the planner's and the follower's parameters.
        obstacles: circular obstacles [m].
        boundary: the polygon the formation stays inside, or None.
        current: the water current the final leg follows [m/s] (east, north).
        object_radius_m: the object's radius [m] (kept clear of before the
            approach leg).
        drift: the object's free drift over ground [m/s] (east, north): the
            current plus the wind's push on it, or None (unknown: the current).

    Raises:
        ConfigError: an unknown mode, a non-finite current or a non-positive radius.
    """

    mode: GuidanceMode = "point"
    config: GuidanceConfig = field(default=GuidanceConfig())
    obstacles: tuple[Circle, ...] = ()
    boundary: Boundary | None = None
    current: tuple[float, float] = (0.0, 0.0)
    object_radius_m: float = 0.4
    drift: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.mode not in ("point", "planned"):
            raise ConfigError("guidance.mode", self.mode, "must be 'point' or 'planned'")
        require_finite("environment.current[0]", self.current[0])
        require_finite("environment.current[1]", self.current[1])
        if self.drift is not None:
            require_finite("guidance.drift[0]", self.drift[0])
            require_finite("guidance.drift[1]", self.drift[1])
        require_positive("target.radius_m", self.object_radius_m)

    @property
    def planned(self) -> bool:
        """Whether the moving phases follow planned paths."""
        return self.mode == "planned"

    @cached_property
    def boundary_task(self) -> BoundaryTask | None:
        """The merger's boundary task (``clearance_margin_m`` inside), or None without one.

        Built once: its evaluation at the latest positions is kept for the merger.
        """
        if self.boundary is None:
            return None
        return BoundaryTask(self.boundary.vertices, margin=0.5 * self.config.clearance_margin_m)

    @property
    def final_leg_drift(self) -> tuple[float, float]:
        """The drift the final leg follows [m/s].

        The object's free drift if known and ``config.final_leg_follows_drift``,
        else the current.
        """
        if self.drift is not None and self.config.final_leg_follows_drift:
            return self.drift
        return self.current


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
    caging: bool = False
    rope_length_m: float = ROPE_LINE.length_m
    stern_offset_m: float = -STERN_ATTACHMENT[0]
    guidance: GuidanceSetup = field(default=GuidanceSetup())

    def __post_init__(self) -> None:
        if self.role not in ("port", "starboard"):
            raise ConfigError("role", self.role, "must be 'port' or 'starboard'")
        require_finite("goal.x", self.goal[0])
        require_finite("goal.y", self.goal[1])
        require_positive("rope_length_m", self.rope_length_m)
        require_finite("stern_offset_m", self.stern_offset_m)
        VelocityLimits(self.v_max)

    @property
    def is_port(self) -> bool:
        """Whether this supervisor runs on the port vessel."""
        return self.role == "port"
