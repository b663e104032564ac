"""The guidance layer's parameters, each named with its unit and validated.

One frozen :class:`GuidanceConfig` carries everything the planner, the
line-of-sight follower, the speed profile and the re-plan rules read. Every
field is checked on construction (:func:`~hqp_caging.errors.require_positive`
and friends), so an invalid value raises
:class:`~hqp_caging.errors.ConfigError` naming it. docs/guidance.md explains
how the defaults were chosen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from hqp_caging.errors import ConfigError, require_nonnegative, require_positive

__all__ = [
    "MAX_LENGTH_M",
    "MAX_VIA_ANGLES",
    "MIN_CHECK_STEP_M",
    "MIN_HEADING_STEP_RAD",
    "GuidanceConfig",
]


#: Largest length parameter [m]: a few kilometres of local frame.
MAX_LENGTH_M = 5000.0
#: Finest clearance-check spacing [m].
MIN_CHECK_STEP_M = 0.01
#: Finest step between the approach headings tried [rad] (one degree).
MIN_HEADING_STEP_RAD = math.pi / 180.0
#: Most via-poses per ring around an obstacle.
MAX_VIA_ANGLES = 72


@dataclass(frozen=True)
class GuidanceConfig:
    """Parameters of path planning and path following.

    Attributes:
        turning_radius_m: smallest turning radius of the barycenter's path [m]
            at ``cruise_speed_mps``, with the rope and the object in tow, that
            keeps both boats moving forward (no reversal) and on the path.
        miss_turning_radius_m: turning radius of the transport path planned
            after a miss at the goal [m]: the
            formation turns back from the final leg, where the tow is slow,
            on a shorter loop than at the cruise speed.
        approach_turning_radius_m: smallest turning radius of the approach
            path [m] (no object in tow yet, at ``approach_speed_mps``), <=
            ``turning_radius_m``.
        cruise_speed_mps: planned speed of the barycenter along the path [m/s].
        approach_speed_mps: planned barycenter speed along the approach path
            [m/s] (no object in tow yet), >= ``arrival_speed_mps``.
        arrival_speed_mps: speed at the end of the path [m/s], <= cruise.
        boat_speed_mps: the fastest a boat is asked to go [m/s]: the
            planned speed on a turn of radius r is capped at
            boat_speed_mps r / (r + formation_half_width_m) (the outer boat's
            speed), and the reference governor keeps the boat velocities the
            references imply within it; below the boats' speed bound so that
            the merger keeps room to correct.
        max_lead_m: largest lead of the virtual target (the barycenter task's
            desired point) over the closest point of the path [m].
        final_leg_m: length of the straight final leg that ends at the goal [m].
        approach_leg_m: length of the straight leg that ends at the object [m].
        slowdown_m: distance before the end of the path over which the speed
            falls linearly from cruise to arrival speed [m], <= ``final_leg_m``
            (the slow-down happens on the straight final leg).
        orientation_gain: gain of the orientation task on a planned path
            [1/s] (the path's turn rate is its feed-forward; point guidance
            keeps the ``[gains]`` value).
        reference_governor: scale the barycenter and orientation references
            so that the boat velocities they imply stay within
            ``boat_speed_mps`` (:func:`~hqp_caging.guidance.governor_scales`).
        object_steering_lead_m: how far before the goal's final leg the towed
            object, not the barycenter, starts being steered onto the path [m]
            (0: on the final leg only).
        lookahead_m: line-of-sight look-ahead distance Delta [m].
        formation_half_width_m: half the largest distance between the boats
            [m]: the lateral reach of the boats and the rope from the barycenter.
        drift_ramp_s: the object's estimated velocity, added to the approach
            path's rate (the path moves with the object), is ramped in over
            this long from the attempt's start [s] (0: at once): the
            tracker's first estimates are noise.
        approach_boat_speed_mps: the fastest a boat is asked to go on the
            approach [m/s] (the approach profile's turn cap and the governor's
            bound in APPROACH; OVERTAKE, the capture, keeps
            ``boat_speed_mps``), >= ``boat_speed_mps``.
        clearance_margin_m: clearance kept beyond ``formation_half_width_m`` [m].
        replan_cross_track_m: cross-track error beyond which a new path is
            planned from where the formation is [m].
        stall_window_s: window of the along-track progress measure [s].
        stall_progress_m: least progress along the path over the window [m];
            less is a stall (a new path is planned).
        current_threshold_mps: current speed [m/s] from which the final leg
            is aligned with the current (below it: with the straight line from
            where the transport starts).
        miss_full_leg: a re-plan after a miss at the goal keeps the full
            ``final_leg_m`` (no shortened leg: the loop back is flown anyway,
            and the object in tow needs the leg to settle on the line; off
            by default: neutral on the sweep, see CHANGELOG.md, guid6).
        final_leg_follows_drift: the final leg is aligned with the object's
            free drift (current plus the wind's push on it, when the
            supervisor is given it) instead of the current alone (off by
            default: see CHANGELOG.md, guid6).
        short_leg_max_turn_rad: the transport's final leg is shortened (to
            1/2 or 1/4 of ``final_leg_m``) only on a path that turns at most
            this much just before the leg [rad] (a goal close ahead; after
            a turn the object, which cuts it in the rope's bight, needs the
            full leg to come onto the line); None (default): on any path.
            pi/2 was measured: HQP delivered more on the sweep, NSB less
            (see CHANGELOG.md, guid7).
        drift_aim_s: the transport's final leg is laid off the goal up-drift
            by the object's free drift across the leg times this [s] (at
            most 4 m; 0: through the goal). The drift sets the loosely held
            object sideways on the leg's slow end (off by default: worse on
            the sweep, see CHANGELOG.md, guid7).
        short_leg_rule_on_miss: ``short_leg_max_turn_rad`` applies to the
            loop back after a miss too (off by default: the transport's
            first path only; on, NSB lost 3 of the robustness set, see
            CHANGELOG.md, guid7).
        final_leg_crab_max_rad: on the final leg the formation faces into
            the towed object's flow: along its velocity relative to the
            object's free drift (the leg's tangent times the speed made good,
            minus the drift), at most this far off the leg's tangent [rad]
            (0: along the tangent). The object trails the rope's bight
            straight behind the barycenter instead of to one side, so that
            neither boat's rope pulls its stern sideways (off by default:
            neutral on the sweep, see CHANGELOG.md, guid7).
        final_leg_upstream_mps: from this flow speed [m/s] the transport's
            final leg's preferred heading is into the flow (the current, or
            the object's free drift with ``final_leg_upstream_drift``)
            instead of with the current: a
            formation slowing on a leg down a strong current makes little
            speed through the water, the object in the bight meets little
            flow, the rope slackens and the wind sets the object sideways;
            into the current the boats keep steerage and the object's drag
            holds it behind the barycenter. Default 0.1 m/s, half the
            ``arrival_speed_mps``: down a faster flow the object's flow past
            it on the slow end is under half the formation's speed (None:
            always with the current).
        final_leg_upstream_drift: ``final_leg_upstream_mps`` is judged on,
            and the leg heads into, the object's free drift (the current
            plus the wind's push on it) when the supervisor is given it,
            instead of the current (default on: the object in the bight
            trails along its flow relative to its free drift, so the drift,
            not the current alone, decides whether the tow is taut).
        transport_distance_m: the distance task's bound in TRANSPORT [m]
            (None: ``supervisor.distance_bound_m`` throughout, as in the
            paper). The rope leaves each stern towards the bight: the wider
            the boats, the more of its tension pulls the stern sideways,
            which the boat answers with rudder and differential thrust
            taken from its forward thrust. Closer together, the rope trails
            nearer straight aft and the towing formation makes more speed
            (``experiments/turning_radius.py --distance-bound``). Must be
            above ``supervisor.collision_bound_m``; the smaller of it and
            ``supervisor.distance_bound_m`` is used.
        check_step_m: spacing of the clearance checks along a path [m].
        via_angles: via-poses per ring around each obstacle (planner).
        projection_window_m: how far ahead of its last position on the path
            the follower looks for the closest point [m].
        heading_step_rad: step between the alternative approach headings the
            planner tries when the preferred one is blocked [rad].
        heading_max_deviation_rad: largest deviation of an alternative approach
            heading from the preferred one [rad], <= pi.
        heading_cost_m_per_rad: cost of deviating from the preferred approach
            heading, in metres of path per radian [m/rad]: the planner takes a
            heading that far off only if the path is that much shorter.
        search_budget: the most work one planning request may do (all the
            headings and legs of one plan), in checks of one pose pair's
            Dubins words against one obstacle or boundary edge (plus a
            set-up charge per batch); when it is spent the request fails
            (:class:`~hqp_caging.errors.SearchBudgetError`) and the
            supervisor keeps its current guidance and tries again later, the
            search graph built so far kept. ``inf``: unbounded.

    Every length is at most :data:`MAX_LENGTH_M`, ``check_step_m`` at least
    :data:`MIN_CHECK_STEP_M`, ``heading_step_rad`` at least
    :data:`MIN_HEADING_STEP_RAD` and ``via_angles`` at most
    :data:`MAX_VIA_ANGLES`: the planner's work grows with each of them.
    """

    turning_radius_m: float = 20.0
    approach_turning_radius_m: float = 12.0
    miss_turning_radius_m: float = 14.0
    cruise_speed_mps: float = 0.9
    approach_speed_mps: float = 1.2
    arrival_speed_mps: float = 0.2
    boat_speed_mps: float = 1.2
    max_lead_m: float = 4.0
    final_leg_m: float = 30.0
    approach_leg_m: float = 12.0
    slowdown_m: float = 12.0
    lookahead_m: float = 8.0
    object_steering_lead_m: float = 0.0
    orientation_gain: float = 0.5
    reference_governor: bool = True
    formation_half_width_m: float = 7.0
    approach_boat_speed_mps: float = 1.2
    drift_ramp_s: float = 0.0
    clearance_margin_m: float = 2.0
    replan_cross_track_m: float = 8.0
    stall_window_s: float = 60.0
    stall_progress_m: float = 2.0
    current_threshold_mps: float = 0.03
    final_leg_follows_drift: bool = False
    miss_full_leg: bool = False
    short_leg_max_turn_rad: float | None = None
    short_leg_rule_on_miss: bool = False
    final_leg_crab_max_rad: float = 0.0
    drift_aim_s: float = 0.0
    final_leg_upstream_mps: float | None = 0.1
    final_leg_upstream_drift: bool = True
    transport_distance_m: float | None = 12.0
    check_step_m: float = 0.25
    via_angles: int = 12
    projection_window_m: float = 30.0
    heading_step_rad: float = math.pi / 12.0
    heading_max_deviation_rad: float = math.pi / 2.0
    heading_cost_m_per_rad: float = 40.0
    goal_heading_cost_m_per_rad: float = 10.0
    approach_heading_cost_m_per_rad: float = 20.0
    search_budget: float = 150_000.0

    def __post_init__(self) -> None:
        for name in (
            "turning_radius_m",
            "approach_turning_radius_m",
            "miss_turning_radius_m",
            "cruise_speed_mps",
            "approach_speed_mps",
            "arrival_speed_mps",
            "boat_speed_mps",
            "approach_boat_speed_mps",
            "final_leg_m",
            "approach_leg_m",
            "slowdown_m",
            "lookahead_m",
            "replan_cross_track_m",
            "stall_window_s",
            "stall_progress_m",
            "check_step_m",
            "projection_window_m",
            "heading_step_rad",
            "orientation_gain",
        ):
            require_positive(f"guidance.{name}", getattr(self, name))
        for name in (
            "formation_half_width_m",
            "max_lead_m",
            "object_steering_lead_m",
            "drift_ramp_s",
            "clearance_margin_m",
            "current_threshold_mps",
            "heading_max_deviation_rad",
            "heading_cost_m_per_rad",
            "goal_heading_cost_m_per_rad",
            "approach_heading_cost_m_per_rad",
            "final_leg_crab_max_rad",
            "drift_aim_s",
        ):
            require_nonnegative(f"guidance.{name}", getattr(self, name))
        if isinstance(self.via_angles, bool) or not (
            isinstance(self.via_angles, int) and 4 <= self.via_angles <= MAX_VIA_ANGLES
        ):
            raise ConfigError(
                "guidance.via_angles",
                self.via_angles,
                f"must be an integer in [4, {MAX_VIA_ANGLES}]",
            )
        if self.transport_distance_m is not None:  # None: the paper's bound throughout
            require_positive("guidance.transport_distance_m", self.transport_distance_m)
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name.endswith("_m") and value is not None and value > MAX_LENGTH_M:
                raise ConfigError(f"guidance.{f.name}", value, f"must be <= {MAX_LENGTH_M:g} m")
        if self.check_step_m < MIN_CHECK_STEP_M:
            raise ConfigError(
                "guidance.check_step_m", self.check_step_m, f"must be >= {MIN_CHECK_STEP_M:g} m"
            )
        if self.heading_step_rad < MIN_HEADING_STEP_RAD:
            raise ConfigError(
                "guidance.heading_step_rad",
                self.heading_step_rad,
                f"must be >= {MIN_HEADING_STEP_RAD:.4f} rad (1 degree)",
            )
        if not (
            isinstance(self.search_budget, (int, float))
            and not isinstance(self.search_budget, bool)
            and self.search_budget >= 1000.0
        ):
            raise ConfigError(
                "guidance.search_budget", self.search_budget, "must be >= 1000 (inf: unbounded)"
            )
        if self.short_leg_max_turn_rad is not None:  # None: off
            require_nonnegative("guidance.short_leg_max_turn_rad", self.short_leg_max_turn_rad)
        if self.final_leg_upstream_mps is not None:  # None: off
            require_nonnegative("guidance.final_leg_upstream_mps", self.final_leg_upstream_mps)
        if self.final_leg_crab_max_rad >= math.pi / 2.0:
            raise ConfigError(
                "guidance.final_leg_crab_max_rad",
                self.final_leg_crab_max_rad,
                "must be < pi/2 (the formation would face across the leg)",
            )
        for name in (
            "reference_governor",
            "final_leg_follows_drift",
            "miss_full_leg",
            "short_leg_rule_on_miss",
            "final_leg_upstream_drift",
        ):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"guidance.{name}", getattr(self, name), "must be true or false")
        if self.arrival_speed_mps > self.cruise_speed_mps:
            raise ConfigError(
                "guidance.arrival_speed_mps", self.arrival_speed_mps, "must be <= cruise_speed_mps"
            )
        if self.arrival_speed_mps > self.approach_speed_mps:
            raise ConfigError(
                "guidance.arrival_speed_mps",
                self.arrival_speed_mps,
                "must be <= approach_speed_mps",
            )
        if self.approach_turning_radius_m > self.turning_radius_m:
            raise ConfigError(
                "guidance.approach_turning_radius_m",
                self.approach_turning_radius_m,
                "must be <= turning_radius_m",
            )
        if self.approach_boat_speed_mps < self.boat_speed_mps:
            raise ConfigError(
                "guidance.approach_boat_speed_mps",
                self.approach_boat_speed_mps,
                "must be >= boat_speed_mps",
            )
        if self.slowdown_m > self.final_leg_m:
            raise ConfigError("guidance.slowdown_m", self.slowdown_m, "must be <= final_leg_m")
        if self.heading_max_deviation_rad > math.pi:
            raise ConfigError(
                "guidance.heading_max_deviation_rad",
                self.heading_max_deviation_rad,
                "must be <= pi",
            )

    def transport_bound(self, distance_bound_m: float) -> float | None:
        """The distance task's bound in TRANSPORT [m] given the supervisor's ``distance_bound_m``.

        The smaller of the two; None when ``transport_distance_m`` is unset or
        not below ``distance_bound_m`` (the supervisor's bound holds).
        """
        close = self.transport_distance_m
        return close if close is not None and close < distance_bound_m else None

    @property
    def clearance_m(self) -> float:
        """Required distance of the barycenter's path from obstacles and boundary [m]."""
        return self.formation_half_width_m + self.clearance_margin_m

    @property
    def curvature_max(self) -> float:
        """Largest curvature of a planned path, 1 / turning_radius_m [1/m]."""
        return 1.0 / self.turning_radius_m
