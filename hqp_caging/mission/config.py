"""The supervisor's configuration: task gains, the state machine's thresholds, its tuning.

:class:`GainConfig` and :class:`SupervisorConfig` are what a scenario file's
``[gains]`` and ``[supervisor]`` tables set; the boats and the simulator build
the same supervisor from them. :class:`SupervisorTuning` holds the thresholds
inside the state machine's judgements (how a capture, a loss, a release or a
return to the hold point is judged), which no scenario file sets.

All three are frozen dataclasses validated on construction: an invalid value
raises :class:`~hqp_caging.errors.ConfigError` naming the field (the bare
field name; the scenario loader prefixes the table, ``supervisor.lost_ticks``).
Integer-valued floats are stored as floats.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, fields

from hqp_caging.errors import (
    ConfigError,
    require_int_range,
    require_nonnegative,
    require_positive,
)
from hqp_caging.interfaces.phase import MOVING_PHASES, Phase

__all__ = ["GainConfig", "SupervisorConfig", "SupervisorTuning"]


def _validate(obj: object, positive: tuple[str, ...], nonnegative: tuple[str, ...] = ()) -> None:
    """Check the float fields of a frozen dataclass and store them as floats."""
    for name in positive:
        object.__setattr__(obj, name, require_positive(name, getattr(obj, name)))
    for name in nonnegative:
        object.__setattr__(obj, name, require_nonnegative(name, getattr(obj, name)))


@dataclass(frozen=True)
class GainConfig:
    """Task gains [1/s] (paper section VI); each finite and > 0.

    Attributes:
        barycenter: barycenter task gain [1/s].
        orientation: orientation task gain [1/s].
        distance: distance (maximum separation) task gain [1/s].
        collision: collision (minimum separation) task gain [1/s].
        cross: cross-avoidance task gain [1/s].
    """

    barycenter: float = 0.1
    orientation: float = 1.0
    distance: float = 1.0
    collision: float = 1.0
    cross: float = 0.2

    def __post_init__(self) -> None:
        _validate(self, tuple(f.name for f in fields(self)))


@dataclass(frozen=True)
class SupervisorConfig:
    """Thresholds of the finite-state machine (paper sections III-A and VI).

    Attributes:
        approach_threshold_m: APPROACH ends when the barycenter is this close to
            the target [m]; also the depth behind the vessels' line within which
            a target counts as passed between them.
        overtake_past_m: OVERTAKE ends this far past the target [m].
        overtake_lead_m: OVERTAKE aims this much further ahead [m].
        release_radius_m: TRANSPORT ends within this distance of the goal [m].
        release_pass_margin_m: extra radius once the goal is behind or the
            object recedes, and for the dwell's mean [m].
        distance_bound_m: maximum separation of the vessels [m].
        collision_bound_m: minimum separation of the vessels [m], below
            ``distance_bound_m``.
        cross_margin_m: lateral margin of the cross-avoidance task and of the
            twist test [m].
        release_hold_s: RELEASE lasts this long before DONE [s].
        release_dwell_s: an object hovering near the goal this long is released [s].
        orientation_rate_rad_s: turn rate of the orientation reference [rad/s].
        no_backward_phases: names of the moving phases in which the
            no-backward-motion bound is on.
        orientation_lead_rad: the reference leads the formation's angle by at
            most this [rad].
        turn_first_rad: a turn larger than this is flown forward (turn first) [rad].
        turn_lead_m: during a turn first, the barycenter aims this far ahead [m].
        turn_first_rate_rad_s: turn rate of the reference during a turn first [rad/s].
        peer_timeout_s: HOLD after this long without a peer message [s].
        lost_ticks: the object out of reach for this many consecutive ticks is lost.
        caged_confirm_ticks: APPROACH ends when the object has been inside the U
            for this many consecutive ticks.
        lost_margin_m: the object is out of reach when this far outside it [m].
        release_open_speed_mps: each vessel's outward speed in RELEASE with an
            object [m/s].
        transport_stall_s: no progress of the object for this long near the goal
            starts a new pass [s].
        transport_stall_progress_m: progress means coming this much closer [m].
    """

    approach_threshold_m: float = 3.0
    overtake_past_m: float = 5.0
    overtake_lead_m: float = 10.0
    release_radius_m: float = 2.0
    release_pass_margin_m: float = 0.25
    distance_bound_m: float = 14.0
    collision_bound_m: float = 8.0
    cross_margin_m: float = 1.0
    release_hold_s: float = 5.0
    release_dwell_s: float = 20.0
    orientation_rate_rad_s: float = 0.03
    no_backward_phases: tuple[str, ...] = tuple(p.name for p in MOVING_PHASES)
    orientation_lead_rad: float = 0.08
    turn_first_rad: float = 1.0
    turn_lead_m: float = 4.0
    turn_first_rate_rad_s: float = 0.05
    peer_timeout_s: float = 5.0
    lost_ticks: int = 10
    caged_confirm_ticks: int = 3
    lost_margin_m: float = 2.0
    release_open_speed_mps: float = 0.4
    transport_stall_s: float = 90.0
    transport_stall_progress_m: float = 1.0

    def __post_init__(self) -> None:
        _validate(
            self,
            positive=(
                "approach_threshold_m",
                "overtake_past_m",
                "overtake_lead_m",
                "release_radius_m",
                "distance_bound_m",
                "collision_bound_m",
                "release_dwell_s",
                "orientation_rate_rad_s",
                "orientation_lead_rad",
                "turn_first_rad",
                "turn_lead_m",
                "turn_first_rate_rad_s",
                "peer_timeout_s",
                "transport_stall_s",
                "transport_stall_progress_m",
            ),
            nonnegative=(
                "release_pass_margin_m",
                "cross_margin_m",
                "release_hold_s",
                "lost_margin_m",
                "release_open_speed_mps",
            ),
        )
        require_int_range("lost_ticks", self.lost_ticks, 1)
        require_int_range("caged_confirm_ticks", self.caged_confirm_ticks, 1)
        if not self.collision_bound_m < self.distance_bound_m:
            raise ConfigError(
                "collision_bound_m",
                self.collision_bound_m,
                f"must be < distance_bound_m ({self.distance_bound_m})",
            )
        moving = tuple(p.name for p in MOVING_PHASES)
        names = self.no_backward_phases
        if not all(isinstance(n, str) and n in moving for n in names):
            raise ConfigError(
                "no_backward_phases", names, f"must be a list of phases among {', '.join(moving)}"
            )
        object.__setattr__(self, "no_backward_phases", tuple(names))

    @functools.cached_property
    def backward_bounded(self) -> frozenset[Phase]:
        """The phases in which the no-backward-motion bound is on."""
        return frozenset(Phase[n] for n in self.no_backward_phases)


@dataclass(frozen=True)
class SupervisorTuning:
    """Thresholds of the supervisor's judgements that no scenario file sets.

    Attributes:
        peer_extrapolation_max_s: a peer report is extrapolated along its
            velocity over at most this age [s].
        reference_settled_rad: the orientation reference within this of its
            target angle gets no rate feed-forward [rad].
        bearing_hold_factor: within this multiple of ``approach_threshold_m``
            of its goal the bearing to it is noise and the orientation
            reference is kept [-].
        twist_confirm_ticks: the vessels seen crossed for this many
            consecutive ticks raise EMERGENCY.
        emergency_cross_gain_factor: in EMERGENCY the cross task's gain is this
            multiple of the cross gain [-].
        cage_front_m: the U, as the vessels judge it, starts this far behind
            the line joining them [m].
        cage_depth_rope_fraction: depth of the U as a fraction of the rope length [-].
        passed_between_inset_m: a target counts as passed between the vessels
            within half their separation less this of the barycenter [m].
        overtake_caged_ticks: OVERTAKE ends, with an object, only once it has
            been inside the U for this many consecutive ticks.
        overtake_retry_margin_m: OVERTAKE with an object not caged retries
            once the run is within this of its aim point [m].
        moving_speed_mps: an object slower than this is neither closing on nor
            receding from the goal [m/s].
        release_gain_horizon_s: horizon over which the object's closing on the
            goal is projected [s].
        release_min_gain_m: within the release radius the object is released
            once it would come less than this much closer over the horizon [m].
        release_rebound_m: within the release radius the object is released
            once it is this much farther from the goal than its closest
            approach within the radius [m].
        release_rebound_sigmas: ... and, while the tracked velocity still
            closes on the goal, more than this many standard deviations of
            the tracked position (:attr:`Belief.target_std_m`) farther: a
            rebound that noise could make is not taken for one [-].
        release_dwell_band_m: the dwell window holds only reports within
            ``release_radius_m`` plus this of the goal [m].
        stall_radius_rope_fraction: a stalled transport starts a new pass only
            within this fraction of the rope length from the goal [-].
        steer_depth_rope_fraction: the object's depth behind the barycenter,
            by which the barycenter aims past the goal, is capped at this
            fraction of the rope length [-].
        hold_deadband_m: in HOLD, no command within this of the hold point [m].
        hold_gain_per_s: in HOLD, return speed per metre from the hold point [1/s].
        hold_speed_fraction: in HOLD, the return speed is capped at this
            fraction of the speed bound [-].
    """

    peer_extrapolation_max_s: float = 2.0
    reference_settled_rad: float = 1e-3
    bearing_hold_factor: float = 2.0
    twist_confirm_ticks: int = 3
    emergency_cross_gain_factor: float = 5.0
    cage_front_m: float = 0.5
    cage_depth_rope_fraction: float = 0.75
    passed_between_inset_m: float = 1.0
    overtake_caged_ticks: int = 2
    overtake_retry_margin_m: float = 1.0
    moving_speed_mps: float = 0.05
    release_gain_horizon_s: float = 3.0
    release_min_gain_m: float = 0.3
    release_rebound_m: float = 0.2
    release_rebound_sigmas: float = 1.0
    release_dwell_band_m: float = 1.5
    stall_radius_rope_fraction: float = 0.5
    steer_depth_rope_fraction: float = 0.5
    hold_deadband_m: float = 2.0
    hold_gain_per_s: float = 0.2
    hold_speed_fraction: float = 0.5

    def __post_init__(self) -> None:
        ints = ("twist_confirm_ticks", "overtake_caged_ticks")
        for name in ints:
            require_int_range(name, getattr(self, name), 1)
        _validate(
            self,
            positive=tuple(
                f.name
                for f in fields(self)
                if f.name not in ints
                and f.name not in ("cage_front_m", "hold_deadband_m", "release_rebound_sigmas")
            ),
            nonnegative=("cage_front_m", "hold_deadband_m", "release_rebound_sigmas"),
        )
