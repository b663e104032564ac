"""Line-of-sight path following: the barycenter and orientation references of the merger.

The follower turns a :class:`~hqp_caging.guidance.path.Path` and the
formation's barycenter sigma_b into the references of the barycenter and
orientation tasks (the tasks' desired values and rates):

* the closest point of the path, at arc length s with tangent angle gamma and
  signed cross-track error e (positive left), is the desired barycenter
  sigma_b,d;
* the *line-of-sight course* aims at the point the look-ahead distance Delta
  ahead along the tangent: chi_d = gamma - atan(e / Delta);
* the desired barycenter velocity is sigma_dot_b,d = U(s) [cos chi_d, sin chi_d],
  with U(s) the speed profile;
* the desired formation orientation is the path's tangent angle,
  sigma_o,d = gamma (sigma_o = atan2(d_y, d_x) + pi/2 with d = p_s - p_p: the
  formation faces along the path), with the rate sigma_dot_o,d = kappa ds/dt,
  ds/dt = U cos(chi_d - gamma) / (1 - kappa e). Off the path the formation
  keeps facing along it while its barycenter closes on it at the course chi_d
  (|chi_d - gamma| < pi/2, so the velocity stays ahead of the no-backward
  bound's axis); facing along chi_d instead would pass the cross-track
  error's noise on to the orientation task, which the boats answer by
  slowing the inner one. The course and its closed-loop rate
  d chi_d / dt = kappa ds/dt + Delta U e / (e^2 + Delta^2)^(3/2) are returned
  too, for a single vehicle that steers its heading to the course.

A point moving at sigma_dot_b,d has de/dt = U sin(chi_d - gamma)
= -U e / sqrt(e^2 + Delta^2): the cross-track error decays on lines and arcs
alike, at the rate U / Delta near the path. The barycenter task adds
Lambda (sigma_b,d - sigma_b) = -Lambda e n, which only speeds this up.

Beyond its ends the path is extended straight along its end tangents, so a
formation that overshoots the goal is led on along the final leg at the
arrival speed, never back (the formation cannot reverse); the supervisor
decides to release or to plan anew.

:class:`ProgressMonitor` measures cross-track error and along-track progress
over a window, the inputs of the re-plan decisions (off the path, stalled).
"""

from __future__ import annotations

import logging
import math
import sys
from collections import deque
from dataclasses import dataclass
from typing import Any

from hqp_caging._types import fast_init
from hqp_caging.errors import StateError, require_nonnegative, require_positive
from hqp_caging.guidance.config import GuidanceConfig
from hqp_caging.guidance.path import Path, Pose
from hqp_caging.interfaces.geometry import wrap_angle

__all__ = [
    "GuidanceReference",
    "LosFollower",
    "PathStatus",
    "ProgressMonitor",
    "SpeedProfile",
    "VirtualTarget",
    "los_reference",
    "point_at",
    "prepare_compiled_reference",
]

log = logging.getLogger(__name__)


@fast_init
@dataclass(frozen=True)
class SpeedProfile:
    """Planned barycenter speed along a path.

    Cruise speed until ``slowdown_m`` before the end, then a linear fall with
    the distance to go to the arrival speed at the end, and the arrival speed
    past it. On a turn of curvature kappa the outer boat, ``half_width_m``
    out from the barycenter's path, moves at U (1 + |kappa| half_width_m):
    the speed is capped at ``boat_speed_mps`` / (1 + |kappa| half_width_m) so
    that it stays within ``boat_speed_mps`` (never below the arrival speed).

    Attributes:
        cruise_mps: cruise speed [m/s], > 0.
        arrival_mps: speed at the end of the path [m/s], in (0, cruise].
        slowdown_m: length of the slow-down before the end [m], > 0.
        boat_speed_mps: the fastest a boat is asked to go on a turn [m/s] (inf: no cap).
        half_width_m: the boats' distance from the barycenter's path [m].
    """

    cruise_mps: float
    arrival_mps: float
    slowdown_m: float
    boat_speed_mps: float = math.inf
    half_width_m: float = 0.0

    def __post_init__(self) -> None:
        require_positive("speed.cruise_mps", self.cruise_mps)
        require_positive("speed.arrival_mps", self.arrival_mps)
        require_positive("speed.slowdown_m", self.slowdown_m)
        if self.arrival_mps > self.cruise_mps:
            raise StateError("speed.arrival_mps", self.arrival_mps, "must be <= cruise_mps")
        if not self.boat_speed_mps > 0.0:  # inf: no cap
            raise StateError("speed.boat_speed_mps", self.boat_speed_mps, "must be > 0")
        require_nonnegative("speed.half_width_m", self.half_width_m)

    @classmethod
    def from_config(cls, config: GuidanceConfig) -> SpeedProfile:
        """The profile of ``config``'s cruise and arrival speeds, slow-down and turn cap."""
        return cls(
            config.cruise_speed_mps,
            config.arrival_speed_mps,
            config.slowdown_m,
            config.boat_speed_mps,
            config.formation_half_width_m,
        )

    @classmethod
    def approach_from_config(cls, config: GuidanceConfig) -> SpeedProfile:
        """The approach's profile: ``approach_speed_mps`` all along to the object.

        No slow-down (the arrival speed is the approach speed: the capture
        runs through the object) and the turn cap at ``approach_boat_speed_mps``
        (which the arrival floor leaves inactive: the reference governor
        holds the boats to it).
        """
        return cls(
            config.approach_speed_mps,
            config.approach_speed_mps,
            config.slowdown_m,
            config.approach_boat_speed_mps,
            config.formation_half_width_m,
        )

    def speed(self, to_go_m: float, curvature: float = 0.0) -> float:
        """Speed [m/s] with ``to_go_m`` [m] left (<= 0 past the end), on ``curvature`` [1/m]."""
        if to_go_m <= 0.0:
            u = self.arrival_mps
        elif to_go_m >= self.slowdown_m:
            u = self.cruise_mps
        else:
            u = self.arrival_mps + (self.cruise_mps - self.arrival_mps) * to_go_m / self.slowdown_m
        cap = self.boat_speed_mps / (1.0 + abs(curvature) * self.half_width_m)
        return max(min(u, cap), min(self.arrival_mps, u))


@fast_init
@dataclass(frozen=True)
class GuidanceReference:
    """The references of one tick, and where the barycenter is relative to the path.

    Attributes:
        s: arc length of the closest point on the path, extended straight past
            its ends [m] (negative before the start, > length past the end).
        point: sigma_b,d, the closest point of the (extended) path [m].
        velocity: sigma_dot_b,d, the line-of-sight velocity [m/s].
        orientation: sigma_o,d, the path's tangent angle gamma at ``s`` [rad].
        orientation_rate: sigma_dot_o,d = kappa ds/dt [rad/s].
        course: the line-of-sight course chi_d, direction of ``velocity`` [rad].
        course_rate: d chi_d / dt along the closed-loop motion [rad/s].
        speed: U(s) of the speed profile [m/s].
        path_heading: tangent angle gamma at ``s`` [rad].
        curvature: path curvature at ``s`` [1/m] (0 on the extensions).
        cross_track: signed cross-track error e [m] (positive left of the path).
        to_go: distance left to the path's end along it [m] (<= 0 past it).
        aim: the point Delta ahead of ``point`` along the tangent [m], the
            line of sight's aim.
    """

    s: float
    point: tuple[float, float]
    velocity: tuple[float, float]
    orientation: float
    orientation_rate: float
    course: float
    course_rate: float
    speed: float
    path_heading: float
    curvature: float
    cross_track: float
    to_go: float
    aim: tuple[float, float]


def los_reference(
    path: Path,
    position: tuple[float, float],
    lookahead_m: float,
    profile: SpeedProfile,
    s_min: float = -math.inf,
    s_max: float = math.inf,
) -> GuidanceReference:
    """Line-of-sight references for a barycenter at ``position`` [m].

    Args:
        path: the path to follow.
        position: the formation's barycenter sigma_b [m].
        lookahead_m: Delta [m], > 0.
        profile: the speed profile.
        s_min: start of the closest-point search window on the path [m].
        s_max: end of that window [m].

    Raises:
        StateError: ``position`` is not finite.
        ConfigError: ``lookahead_m`` is not positive.
    """
    delta = (
        lookahead_m
        if type(lookahead_m) is float and 0.0 < lookahead_m < math.inf
        else require_positive("los.lookahead_m", lookahead_m)
    )
    kernel = _kernel if _kernel_loaded else _load_kernel()
    if kernel is not None and type(profile) is SpeedProfile:
        qx, qy = position[0], position[1]
        if (
            type(qx) is float
            and type(qy) is float
            and math.isfinite(qx)
            and math.isfinite(qy)
            and max(s_min, 0.0) <= min(s_max, path.length)
        ):  # what project_parts would not refuse: the compiled reference, the same floats
            return _compiled_reference(kernel, path, qx, qy, delta, profile, s_min, s_max)
    return _python_reference(path, position, delta, profile, s_min, s_max)


def _python_reference(
    path: Path,
    position: tuple[float, float],
    delta: float,
    profile: SpeedProfile,
    s_min: float,
    s_max: float,
) -> GuidanceReference:
    """:func:`los_reference` in Python (without numba, and the reference of the kernel's tests)."""
    s_proj, qx, qy, h, curvature, e, along, _, _ = path.project_parts(position, s_min, s_max)
    gamma = wrap_angle(h)  # path.project(...).heading
    s_ext = s_proj + along
    on_path = 0.0 <= s_ext <= path.length
    kappa = curvature if on_path else 0.0
    tx, ty = math.cos(gamma), math.sin(gamma)
    px = qx + along * tx
    py = qy + along * ty
    to_go = path.length - s_ext
    u = profile.speed(to_go, kappa)
    chi = gamma - math.atan2(e, delta)
    vx, vy = u * math.cos(chi), u * math.sin(chi)
    # the path's turn rate at the closest point, and the course's (+ line-of-sight term)
    shrink = max(1.0 - kappa * e, 0.1)
    turn = kappa * u * math.cos(chi - gamma) / shrink
    course_rate = turn + delta * u * e / (e * e + delta * delta) ** 1.5
    return GuidanceReference(
        s=s_ext,
        point=(px, py),
        velocity=(vx, vy),
        orientation=gamma,
        orientation_rate=turn,
        course=chi,
        course_rate=course_rate,
        speed=u,
        path_heading=gamma,
        curvature=kappa,
        cross_track=e,
        to_go=to_go,
        aim=(px + delta * tx, py + delta * ty),
    )


def _compiled_reference(
    kernel: Any,
    path: Path,
    qx: float,
    qy: float,
    delta: float,
    profile: SpeedProfile,
    s_min: float,
    s_max: float,
) -> GuidanceReference:
    """:func:`los_reference` in the compiled kernel (finite ``q``, a window on the path)."""
    s, px, py, vx, vy, gamma, turn, chi, rate, u, heading, kappa, e, to_go, ax, ay = kernel(
        path.packed,
        qx,
        qy,
        float(s_min),
        float(s_max),
        float(delta),
        float(profile.cruise_mps),
        float(profile.arrival_mps),
        float(profile.slowdown_m),
        float(profile.boat_speed_mps),
        float(profile.half_width_m),
    )
    return GuidanceReference(
        s, (px, py), (vx, vy), gamma, turn, chi, rate, u, heading, kappa, e, to_go, (ax, ay)
    )


_kernel: Any = None  # los_kernel
_virtual: Any = None  # virtual_kernel
_kernel_loaded = False


def _load_kernel() -> Any:
    """The compiled reference (:func:`hqp_caging.guidance._los_kernel.los_kernel`), or None.

    Loaded (or compiled and cached, once per checkout) at the first call in a
    process (:func:`prepare_compiled_reference` makes that call at set-up);
    None when numba does not import, the kernel fails to load, or its
    start-up probe disagrees with the Python path.
    """
    global _kernel, _virtual, _kernel_loaded
    if not _kernel_loaded:
        _kernel_loaded = True
        if sys.implementation.name != "cpython" or sys.version_info[:2] != (3, 11):
            # the kernel repeats CPython 3.11's math.hypot, which 3.12 changed
            log.info("compiled line-of-sight reference not used on this Python")
            return None
        try:
            from hqp_caging.guidance._los_kernel import los_kernel, virtual_kernel

            _kernel, _virtual = los_kernel, virtual_kernel
        except Exception as exc:  # ImportError, or numba's errors (no common root)
            log.info("compiled line-of-sight reference unavailable: %s: %s", type(exc), exc)
            _kernel = None
        if _kernel is not None and not _probe(_kernel):
            log.info("compiled line-of-sight reference differs from the Python path, not used")
            _kernel = None
        if _kernel is None:
            _virtual = None
    return _kernel


def _probe(kernel: Any) -> bool:
    """Whether the kernel gives the Python path's references on a line-and-arcs path."""
    from hqp_caging.guidance._los_kernel import py_hypot

    for k in range(1, 200):  # the kernel's distances are math.hypot's, bit for bit
        x, y = math.sin(k) * 10.0 ** (k % 7 - 3), math.cos(3.0 * k) * 0.7**k
        if py_hypot(x, y) != math.hypot(x, y):
            return False
    path = Path.chain(Pose(0.0, 0.0, 0.3), [(0.0, 7.5), (0.1, 12.0), (-0.05, 20.0), (0.0, 5.0)])
    profile = SpeedProfile(0.8, 0.3, 15.0, 1.2, 5.0)
    for qx, qy, lo, hi in ((3.0, 1.5, -2.0, 30.0), (20.0, 12.0, 10.0, 40.0), (50.0, 5.0, 0.0, 1e9)):
        a = _compiled_reference(kernel, path, qx, qy, 4.0, profile, lo, hi)
        b = _python_reference(path, (qx, qy), 4.0, profile, lo, hi)
        if a != b:
            return False
    if _virtual is not None:
        for s0, closest in ((3.0, 2.0), (30.0, 36.0), (44.0, 46.0), (-2.0, -1.5)):
            a_target, b_target = (
                VirtualTarget(path, profile, 5.0),
                VirtualTarget(path, profile, 5.0),
            )
            a_target.s = b_target.s = s0
            a_target._t = b_target._t = 1.0
            got = (a_target._compiled_update(_virtual, 2.0, closest), a_target.s)
            if got != (b_target._python_update(2.0, closest), b_target.s):
                return False
    return True


def prepare_compiled_reference() -> bool:
    """Load the compiled reference now (at set-up, not in the first tick); whether it is used."""
    return _load_kernel() is not None


def point_at(path: Path, s: float) -> tuple[float, float]:
    """The point at arc length ``s`` [m] of ``path``, extended straight past its ends."""
    if 0.0 <= s <= path.length:
        return path.point(s)
    end = 0.0 if s < 0.0 else path.length
    x, y = path.point(end)
    tx, ty = path.tangent(end)
    return (x + (s - end) * tx, y + (s - end) * ty)


class VirtualTarget:
    """sigma_b,d(t): a point that moves along the path at the speed profile's U.

    The line-of-sight reference's closest point only steers the barycenter
    *onto* the path; along it, only the velocity feed-forward drives the
    formation, and a formation with the rope and the object in tow delivers
    part of a commanded velocity (drag the low-level loop does not fully
    compensate). The virtual target is the time-parametrised reference of
    the barycenter task (the paper's sigma_d(t) with sigma_dot_d(t)): its arc
    length s_v advances at U(s_v) and is kept between the closest point s and
    s + ``max_lead_m``. When the formation lags, s_v - s grows and the task's
    gain adds Lambda (s_v - s) along the path, until the formation keeps up
    (an along-track integral action, bounded by Lambda ``max_lead_m``); a
    formation ahead of it pushes it on (it is never behind the closest point).

    Args:
        path: the path.
        profile: the speed profile.
        max_lead_m: the largest lead over the closest point [m], >= 0.
    """

    def __init__(self, path: Path, profile: SpeedProfile, max_lead_m: float) -> None:
        self.path = path
        self.profile = profile
        self.max_lead_m = require_nonnegative("los.max_lead_m", max_lead_m)
        self.s: float | None = None
        self._t = math.nan

    def update(self, t: float, closest_s: float) -> tuple[float, float]:
        """Advance to time ``t`` [s] with the closest point at ``closest_s`` [m]; the point [m].

        After the first call, in the compiled kernel when it is loaded (the
        same floats; plain float arguments and a :class:`SpeedProfile`).

        Raises:
            StateError: ``t`` goes back in time.
        """
        if self.s is not None:
            if t < self._t:
                raise StateError("virtual_target.t", t, "time went back")
            if not _kernel_loaded:
                _load_kernel()
            if (
                _virtual is not None
                and type(self.profile) is SpeedProfile
                and type(self.s) is float
                and type(t) is float
                and type(closest_s) is float
            ):
                return self._compiled_update(_virtual, t, closest_s)
        return self._python_update(t, closest_s)

    def _python_update(self, t: float, closest_s: float) -> tuple[float, float]:
        """:meth:`update` in Python (``t`` checked)."""
        if self.s is None:
            s = closest_s
        else:
            ahead = self.path.curvature(self.s) if 0.0 <= self.s <= self.path.length else 0.0
            s = self.s + self.profile.speed(self.path.length - self.s, ahead) * (t - self._t)
        s = min(max(s, closest_s), closest_s + self.max_lead_m)
        self.s, self._t = s, t
        return point_at(self.path, s)

    def _compiled_update(self, kernel: Any, t: float, closest_s: float) -> tuple[float, float]:
        """:meth:`update` after the first call, in ``kernel`` (plain floats, ``t`` checked)."""
        assert self.s is not None
        p = self.profile
        s, x, y = kernel(
            self.path.packed,
            self.s,
            self._t,
            t,
            closest_s,
            float(self.max_lead_m),
            float(p.cruise_mps),
            float(p.arrival_mps),
            float(p.slowdown_m),
            float(p.boat_speed_mps),
            float(p.half_width_m),
        )
        self.s, self._t = s, t
        return (x, y)


class LosFollower:
    """Follows one path: line-of-sight references with a forward-moving search window.

    The closest point is searched from ``back_m`` behind the last one (at the
    first call: ``s0``, the path's start by default, where a plan from the
    formation's pose begins) to ``window_m`` ahead of it, so that
    the reference keeps to the stretch the formation is on where the path
    passes near itself (a loop of a Dubins word, the final leg running back
    past an earlier turn).

    Args:
        path: the path.
        lookahead_m: Delta [m].
        profile: the speed profile.
        window_m: search window ahead of the last closest point [m].
        back_m: search window behind it [m].
        s0: arc length to search from at the first call [m] (None: the whole
            path, for a formation that may be anywhere along it).
    """

    def __init__(
        self,
        path: Path,
        lookahead_m: float,
        profile: SpeedProfile,
        window_m: float = 30.0,
        back_m: float = 2.0,
        s0: float | None = 0.0,
    ) -> None:
        self.path = path
        self.lookahead_m = require_positive("los.lookahead_m", lookahead_m)
        self.profile = profile
        self.window_m = require_positive("los.window_m", window_m)
        self.back_m = require_nonnegative("los.back_m", back_m)
        self.last_s: float | None = s0

    @classmethod
    def from_config(cls, path: Path, config: GuidanceConfig) -> LosFollower:
        """A follower with ``config``'s look-ahead, speed profile and search window."""
        return cls(
            path,
            config.lookahead_m,
            SpeedProfile.from_config(config),
            window_m=config.projection_window_m,
        )

    def reference(self, position: tuple[float, float]) -> GuidanceReference:
        """References for the barycenter at ``position`` [m]; moves the search window on."""
        if self.last_s is None:
            lo, hi = -math.inf, math.inf
        else:
            base = min(max(self.last_s, 0.0), self.path.length)
            lo, hi = base - self.back_m, base + self.window_m
        ref = los_reference(self.path, position, self.lookahead_m, self.profile, lo, hi)
        self.last_s = ref.s
        return ref


@fast_init
@dataclass(frozen=True)
class PathStatus:
    """How the formation is doing on its path: the inputs of a re-plan decision.

    Attributes:
        cross_track: signed cross-track error [m].
        to_go: distance left to the end of the path [m] (<= 0 past it).
        progress: along-track progress over the window [m] (since the first
            sample while the window is not yet full).
        window_full: the samples span the whole window.
        off_path: |cross_track| exceeds the re-plan threshold.
        stalled: the window is full and ``progress`` is below the least progress.
        finished: the end of the path has been passed.
    """

    cross_track: float
    to_go: float
    progress: float
    window_full: bool
    off_path: bool
    stalled: bool
    finished: bool

    @property
    def replan(self) -> bool:
        """True when a new path should be planned from where the formation is."""
        return self.off_path or (self.stalled and not self.finished)


class ProgressMonitor:
    """Cross-track error and along-track progress over a sliding window.

    Args:
        window_s: length of the window [s].
        min_progress_m: least along-track progress over a full window [m].
        max_cross_track_m: cross-track error beyond which the formation is off its path [m].
    """

    def __init__(self, window_s: float, min_progress_m: float, max_cross_track_m: float) -> None:
        self.window_s = require_positive("progress.window_s", window_s)
        self.min_progress_m = require_positive("progress.min_progress_m", min_progress_m)
        self.max_cross_track_m = require_positive("progress.max_cross_track_m", max_cross_track_m)
        self._samples: deque[tuple[float, float]] = deque()

    @classmethod
    def from_config(cls, config: GuidanceConfig) -> ProgressMonitor:
        """A monitor with ``config``'s stall window, least progress and cross-track threshold."""
        return cls(config.stall_window_s, config.stall_progress_m, config.replan_cross_track_m)

    def reset(self) -> None:
        """Forget the samples (a new path)."""
        self._samples.clear()

    def update(self, t: float, ref: GuidanceReference) -> PathStatus:
        """Add the reference of time ``t`` [s] and return the status.

        Raises:
            StateError: ``t`` goes back in time.
        """
        if self._samples and t < self._samples[-1][0]:
            raise StateError("progress.t", t, "time went back")
        self._samples.append((t, ref.s))
        while len(self._samples) > 1 and self._samples[1][0] <= t - self.window_s:
            self._samples.popleft()
        t0, s0 = self._samples[0]
        full = t - t0 >= self.window_s - 1e-9
        progress = ref.s - s0
        return PathStatus(
            cross_track=ref.cross_track,
            to_go=ref.to_go,
            progress=progress,
            window_full=full,
            off_path=abs(ref.cross_track) > self.max_cross_track_m,
            stalled=full and progress < self.min_progress_m,
            finished=ref.to_go <= 0.0,
        )
