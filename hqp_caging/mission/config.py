"""The supervisor's configuration: task gains and the state machine's thresholds.

These are the values a scenario file's ``[gains]`` and ``[supervisor]`` tables
set; the boats and the simulator build the same supervisor from them.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = ["GainConfig", "SupervisorConfig"]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class GainConfig(_Model):
    """Task gains [1/s] (paper section VI)."""

    barycenter: float = Field(default=0.1, gt=0.0)
    orientation: float = Field(default=1.0, gt=0.0)
    distance: float = Field(default=1.0, gt=0.0)
    collision: float = Field(default=1.0, gt=0.0)
    cross: float = Field(default=0.2, gt=0.0)


class SupervisorConfig(_Model):
    """Thresholds of the finite-state machine [m, s] (paper sections III-A and VI)."""

    approach_threshold_m: float = Field(default=3.0, gt=0.0)
    overtake_past_m: float = Field(default=5.0, gt=0.0)
    overtake_lead_m: float = Field(default=10.0, gt=0.0)
    release_radius_m: float = Field(default=2.0, gt=0.0)
    release_pass_margin_m: float = Field(default=0.25, ge=0.0)
    distance_bound_m: float = Field(default=14.0, gt=0.0)
    collision_bound_m: float = Field(default=8.0, gt=0.0)
    cross_margin_m: float = Field(default=1.0, ge=0.0)
    release_hold_s: float = Field(default=5.0, ge=0.0)
    release_dwell_s: float = Field(default=20.0, gt=0.0)
    orientation_rate_rad_s: float = Field(default=0.03, gt=0.0)
    no_backward_phases: tuple[Literal["APPROACH", "OVERTAKE", "TRANSPORT"], ...] = (
        "APPROACH",
        "OVERTAKE",
        "TRANSPORT",
    )
    orientation_lead_rad: float = Field(default=0.08, gt=0.0)
    turn_first_rad: float = Field(default=1.0, gt=0.0)
    turn_lead_m: float = Field(default=4.0, gt=0.0)
    turn_first_rate_rad_s: float = Field(default=0.05, gt=0.0)
    peer_timeout_s: float = Field(default=5.0, gt=0.0)
    lost_ticks: int = Field(default=10, ge=1)
    caged_confirm_ticks: int = Field(default=3, ge=1)
    lost_margin_m: float = Field(default=2.0, ge=0.0)
    release_open_speed_mps: float = Field(default=0.4, ge=0.0)
    transport_stall_s: float = Field(default=90.0, gt=0.0)
    transport_stall_progress_m: float = Field(default=1.0, gt=0.0)

    @model_validator(mode="after")
    def _ordered(self) -> SupervisorConfig:
        if not self.collision_bound_m < self.distance_bound_m:
            raise ValueError("need collision_bound_m < distance_bound_m")
        return self
