"""Low-level controller: the merger's velocity command -> thrusters and rudder (paper III-C).

The merger (NSB or HQP) gives each vessel a velocity U_NSB in the world frame
(x east, y north) [m/s] at 1 Hz; the low-level loop (10 Hz) holds it between
updates and splits it into a desired speed |U_NSB| and a desired course
chi_NSB = atan2(U_NSB_y, U_NSB_x) [rad, ENU]. Body frame: x forward, y to port;
r > 0 and a positive rudder angle turn the bow to port (counter-clockwise).

* Heading/course autopilot. The desired heading is psi_d = chi_NSB + beta,
  where beta slowly integrates the course error (chi_NSB minus the course over
  ground) when the speed over ground is above ``course_min_speed``: it learns
  the crab angle that current and wind impose (clamped to +-course_max_deg),
  only in steady running (heading error below ``course_band_deg``) so that
  the sideslip of a turn is not mistaken for drift.
  The heading error e = wrap(psi_d - psi) drives a PID yaw-moment demand
  N_d = K_p e - K_d r + K_i int(e) with K_p = m33 omega^2, K_d = 2 zeta omega m33
  (closed-loop natural frequency omega, damping zeta on the hull's yaw
  inertia m33); the integral runs only for |e| < heading_integral_band_deg and
  is clamped (anti-windup). N_d is allocated first to the rudder, whose moment
  per radian is b = k_delta |x_r| u^2 (it grows with speed squared), within its
  angle limit and only above ``rudder_min_speed``; what the rudder cannot give
  goes to differential thrust, Delta T = N / y_t. Every angle is wrapped, so
  a step from 170 deg to -170 deg turns 20 deg the short way.
* Surge control. The speed reference is |U_NSB| times a factor
  s(e) = max(0, 1 - |e| / speed_scale_zero_deg) that falls to zero as the
  heading error grows: full speed only when the heading error is null. A PI on
  the speed along the heading, u = v_x cos psi + v_y sin psi, plus the
  calm-water drag at the reference as feed-forward, gives the common-mode
  thrust; it is saturated after the differential part (heading first), and the
  integrator stops in the direction of saturation (anti-windup).
* Thrust to commands. Each thruster's thrust is turned into a normalised
  motor command by the inverse propeller law
  (:func:`hqp_caging.sim.actuators.motor_command_for_thrust`).

Safety. A command below ``stop_speed`` stops the boat: both motors 0 (no
thrust), rudder centred, integrators reset. A NaN/inf command is rejected with
a logged reason and the previous command held; a command older than
``command_timeout`` stops the boat. A NaN/inf estimate is rejected with a logged
reason and the last valid one is used for up to ``estimate_timeout``, then the
boat stops. Nothing here raises on bad run-time input.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Protocol

from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.actuation import STOP, ActuatorCommand
from hqp_caging.interfaces.geometry import wrap_angle
from hqp_caging.interfaces.hull import VesselParams
from hqp_caging.interfaces.loop import LoopFactory
from hqp_caging.logutil import EpisodeLogger

__all__ = [
    "TELEMETRY_COLUMNS",
    "EstimateLike",
    "LowLevelConfig",
    "LowLevelController",
    "Mode",
]

logger = logging.getLogger(__name__)

_NAN = float("nan")
_TWO_PI = 2.0 * math.pi


class Mode:
    """Controller modes as recorded in the telemetry (float codes)."""

    RUN = 0.0
    STOP_ZERO = 1.0
    STOP_NO_COMMAND = 2.0
    HOLD_ESTIMATE = 3.0
    STOP_NO_ESTIMATE = 4.0


#: Columns of :attr:`LowLevelController.telemetry`.
TELEMETRY_COLUMNS = (
    "t",
    "cmd_vx",
    "cmd_vy",
    "psi_d",
    "heading_error",
    "speed_ref",
    "speed",
    "yaw_moment",
    "thrust",
    "port",
    "starboard",
    "rudder",
    "mode",
)


class EstimateLike(Protocol):
    """What the controller reads from a state estimate (world frame, ENU)."""

    @property
    def x(self) -> float:
        """East position [m]."""
        ...

    @property
    def y(self) -> float:
        """North position [m]."""
        ...

    @property
    def psi(self) -> float:
        """Yaw [rad]."""
        ...

    @property
    def vx(self) -> float:
        """East velocity [m/s]."""
        ...

    @property
    def vy(self) -> float:
        """North velocity [m/s]."""
        ...

    @property
    def r(self) -> float:
        """Yaw rate [rad/s]."""
        ...


@dataclass(frozen=True)
class LowLevelConfig:
    """Gains and limits of the low-level controller.

    Attributes:
        heading_omega: closed-loop natural frequency of the heading loop [rad/s].
        heading_zeta: closed-loop damping ratio of the heading loop [-].
        heading_integral_time: T_i, K_i = K_p / T_i [s]; 0 disables the integral.
        heading_integral_band_deg: integrate only below this heading error [deg].
        heading_integral_limit: clamp of the integral yaw moment [N m].
        speed_kp: proportional gain of the surge PI [N s/m].
        speed_ki: integral gain of the surge PI [N/m].
        speed_integral_limit: clamp of the surge integral [N] (the drag feed-forward
            carries the steady thrust; the integral only trims it).
        speed_scale_zero_deg: heading error at which the speed reference reaches 0 [deg].
        max_speed: speed-reference limit [m/s] (None: the hull's top speed).
        stop_speed: commands slower than this stop the boat [m/s].
        command_timeout: stop if no valid command for this long [s].
        estimate_timeout: stop if no valid estimate for this long [s].
        course_gain: rate of the crab-angle learning [1/s] (0 disables it).
        course_min_speed: learn the crab angle only above this speed over ground [m/s].
        course_max_deg: crab-angle limit; no learning beyond this course error [deg].
        course_band_deg: learn only while the heading error is below this [deg].
        rudder_min_speed: use the rudder only above this surge speed [m/s].
    """

    heading_omega: float = 1.0
    heading_zeta: float = 1.0
    heading_integral_time: float = 20.0
    heading_integral_band_deg: float = 15.0
    heading_integral_limit: float = 0.5
    speed_kp: float = 15.0
    speed_ki: float = 4.0
    speed_integral_limit: float = 2.0
    speed_scale_zero_deg: float = 60.0
    max_speed: float | None = None
    stop_speed: float = 0.02
    command_timeout: float = 3.0
    estimate_timeout: float = 1.0
    course_gain: float = 0.05
    course_min_speed: float = 0.3
    course_max_deg: float = 30.0
    course_band_deg: float = 5.0
    rudder_min_speed: float = 0.2

    def __post_init__(self) -> None:
        positive = (
            "heading_omega",
            "heading_zeta",
            "speed_scale_zero_deg",
            "command_timeout",
            "estimate_timeout",
            "course_max_deg",
            "course_band_deg",
        )
        nonnegative = (
            "heading_integral_time",
            "heading_integral_band_deg",
            "heading_integral_limit",
            "speed_kp",
            "speed_ki",
            "speed_integral_limit",
            "stop_speed",
            "course_gain",
            "course_min_speed",
            "rudder_min_speed",
        )
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ConfigError(f"lowlevel.{name}", value, "must be a finite number > 0")
        for name in nonnegative:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"lowlevel.{name}", value, "must be a finite number >= 0")
        if self.max_speed is not None and not (
            math.isfinite(self.max_speed) and self.max_speed > 0.0
        ):
            raise ConfigError("lowlevel.max_speed", self.max_speed, "must be > 0 [m/s] or None")


class LowLevelController:
    """Heading/course autopilot and surge PI for one hull (see the module docstring).

    Args:
        params: the hull's model coefficients (gains, allocation and limits derive
            from them).
        config: gains and limits.
        name: used in log messages.
    """

    columns = TELEMETRY_COLUMNS

    def __init__(
        self,
        params: VesselParams,
        config: LowLevelConfig | None = None,
        name: str = "lowlevel",
    ) -> None:
        self.params = params
        self.config = c = LowLevelConfig() if config is None else config
        self.name = name
        self._log = EpisodeLogger(logger, name)
        m33 = params.m33
        self.kp = m33 * c.heading_omega**2
        self.kd = 2.0 * c.heading_zeta * c.heading_omega * m33
        self.ki = 0.0 if c.heading_integral_time == 0.0 else self.kp / c.heading_integral_time
        self._band = math.radians(c.heading_integral_band_deg)
        self._course_max = math.radians(c.course_max_deg)
        self._course_band = math.radians(c.course_band_deg)
        self._e_zero = math.radians(c.speed_scale_zero_deg)
        self._u_max = params.top_speed if c.max_speed is None else c.max_speed
        self._t_fwd = params.thrust_forward
        self._t_rev = params.thrust_reverse
        self._y_t = params.thruster_offset
        self._x_u = params.surge_linear
        self._x_uu = params.surge_quadratic
        self._rudder_gain = params.rudder_lift_gain * abs(params.rudder_x)
        self._delta_max = params.rudder_max_angle
        # command and state
        self._cmd_vx = 0.0
        self._cmd_vy = 0.0
        self._t_cmd = -math.inf
        self._have_cmd = False
        self._ff_x = 0.0
        self._ff_n = 0.0
        self._est: EstimateLike | None = None
        self._t_est = -math.inf
        self._t_prev: float | None = None
        self._i_psi = 0.0
        self._i_u = 0.0
        self._beta = 0.0
        self.output: ActuatorCommand = STOP
        self.telemetry: tuple[float, ...] = (0.0, *([_NAN] * (len(TELEMETRY_COLUMNS) - 2)), 0.0)

    @classmethod
    def factory(cls, config: LowLevelConfig | None = None) -> LoopFactory:
        """A :data:`~hqp_caging.interfaces.loop.LoopFactory` building this loop with ``config``."""

        def build(params: VesselParams, name: str) -> LowLevelController:
            return cls(params, config, name=name)

        return build

    # ------------------------------------------------------------ inputs
    def set_command(self, t: float, vx: float, vy: float) -> bool:
        """Hold a new velocity command (vx, vy) [m/s] in the world frame, given at ``t`` [s].

        Returns:
            False if a value is NaN or infinite: the command is rejected, the reason
            logged and the previous command kept (it times out after
            ``command_timeout``).
        """
        if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(t)):
            self._log.report(
                "command", "velocity command (%r, %r) at t=%r rejected: not finite", vx, vy, t
            )
            return False
        if self._log.episodes:
            self._log.clear("command")
        self._cmd_vx = float(vx)
        self._cmd_vy = float(vy)
        self._t_cmd = float(t)
        self._have_cmd = True
        return True

    def set_feedforward(self, surge_force: float, yaw_moment: float) -> bool:
        """Hold a measured external load on the hull for feed-forward compensation.

        Args:
            surge_force: external force along the body x axis [N] (the rope
                pulling astern is negative).
            yaw_moment: external yaw moment [N m] (counter-clockwise positive).

        The surge PI adds ``-surge_force`` to its common-mode thrust and the
        heading loop adds ``-yaw_moment`` to its yaw-moment demand, so a steady
        pull (the rope's tension at the stern, from a load cell) is cancelled
        before the integrators have to learn it. Non-finite values are
        rejected (logged) and the feed-forward is cleared.

        Returns:
            False if a value was rejected.
        """
        if not (math.isfinite(surge_force) and math.isfinite(yaw_moment)):
            self._log.report(
                "feedforward", "feed-forward (%r, %r) rejected: not finite", surge_force, yaw_moment
            )
            self._ff_x = self._ff_n = 0.0
            return False
        self._ff_x = float(surge_force)
        self._ff_n = float(yaw_moment)
        return True

    @property
    def command(self) -> tuple[float, float]:
        """The velocity command being held (vx, vy) [m/s]."""
        return self._cmd_vx, self._cmd_vy

    def reset(self) -> None:
        """Clear the integrators and the learnt crab angle."""
        self._i_psi = 0.0
        self._i_u = 0.0
        self._beta = 0.0

    # ------------------------------------------------------------- update
    def _stop(self, t: float, mode: float) -> ActuatorCommand:
        self.reset()
        self.output = STOP
        self.telemetry = (
            t,
            self._cmd_vx,
            self._cmd_vy,
            _NAN,
            _NAN,
            0.0,
            _NAN,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            mode,
        )
        return STOP

    def update(self, t: float, estimate: EstimateLike) -> ActuatorCommand:
        """Compute the actuator commands at time ``t`` [s] from the state ``estimate``.

        Returns:
            The :class:`ActuatorCommand` (also kept in :attr:`output`); the
            diagnostics row is in :attr:`telemetry`.
        """
        c = self.config
        t_prev = self._t_prev
        dt = 0.0 if t_prev is None else t - t_prev
        dt = 0.0 if dt < 0.0 else (1.0 if dt > 1.0 else dt)
        self._t_prev = t
        # ---- estimate (a NaN or inf anywhere makes the sum non-finite)
        mode = Mode.RUN
        e = estimate
        if math.isfinite(e.x + e.y + e.psi + e.vx + e.vy + e.r):
            if self._log.episodes:
                self._log.clear("estimate")
            self._est = e
            self._t_est = t
        else:
            self._log.report(
                "estimate",
                "state estimate (x=%r, y=%r, psi=%r, vx=%r, vy=%r, r=%r) rejected: not finite",
                e.x,
                e.y,
                e.psi,
                e.vx,
                e.vy,
                e.r,
            )
            if self._est is None or t - self._t_est > c.estimate_timeout:
                return self._stop(t, Mode.STOP_NO_ESTIMATE)
            e = self._est
            mode = Mode.HOLD_ESTIMATE
        # ---- command
        if not self._have_cmd or t - self._t_cmd > c.command_timeout:
            if self._have_cmd:
                self._log.report(
                    "timeout", "no valid command since t=%.2f s: stopping", self._t_cmd
                )
            return self._stop(t, Mode.STOP_NO_COMMAND)
        if self._log.episodes:
            self._log.clear("timeout")
        vx_c, vy_c = self._cmd_vx, self._cmd_vy
        speed_cmd = math.hypot(vx_c, vy_c)
        if speed_cmd < c.stop_speed:
            return self._stop(t, Mode.STOP_ZERO)
        if speed_cmd > self._u_max:
            speed_cmd = self._u_max
        chi_d = math.atan2(vy_c, vx_c)
        psi = e.psi
        cs = math.cos(psi)
        sn = math.sin(psi)
        vx, vy, r = e.vx, e.vy, e.r
        psi_d = wrap_angle(chi_d + self._beta)
        e_psi = wrap_angle(psi_d - psi)
        abs_e = e_psi if e_psi >= 0.0 else -e_psi
        # ---- course correction (crab angle), learnt in steady running only
        if (
            c.course_gain > 0.0
            and dt > 0.0
            and abs_e < self._course_band
            and math.hypot(vx, vy) > c.course_min_speed
        ):
            e_chi = math.remainder(chi_d - math.atan2(vy, vx), _TWO_PI)
            if -self._course_max < e_chi < self._course_max:
                beta = self._beta + c.course_gain * e_chi * dt
                cm = self._course_max
                self._beta = -cm if beta < -cm else (cm if beta > cm else beta)
        # ---- heading PID -> yaw moment
        if self.ki > 0.0 and abs_e < self._band:
            lim = c.heading_integral_limit
            i_psi = self._i_psi + self.ki * e_psi * dt
            self._i_psi = -lim if i_psi < -lim else (lim if i_psi > lim else i_psi)
        n_d = self.kp * e_psi - self.kd * r + self._i_psi - self._ff_n
        # ---- surge PI -> common-mode thrust
        scale = 1.0 - abs_e / self._e_zero
        speed_ref = speed_cmd * scale if scale > 0.0 else 0.0
        u = vx * cs + vy * sn
        e_u = speed_ref - u
        drag = (self._x_u + self._x_uu * speed_ref) * speed_ref
        thrust = drag + c.speed_kp * e_u + self._i_u - self._ff_x
        # ---- allocation: rudder first, then differential thrust
        delta = 0.0
        n_rudder = 0.0
        if u > c.rudder_min_speed:
            b = self._rudder_gain * u * u
            dm = self._delta_max
            delta = n_d / b
            delta = -dm if delta < -dm else (dm if delta > dm else delta)
            n_rudder = b * delta
        diff = (n_d - n_rudder) / self._y_t  # T_starboard - T_port
        t_fwd, t_rev = self._t_fwd, self._t_rev
        d_max = t_fwd + t_rev
        diff = -d_max if diff < -d_max else (d_max if diff > d_max else diff)
        abs_diff = diff if diff >= 0.0 else -diff
        lo = abs_diff - 2.0 * t_rev
        hi = 2.0 * t_fwd - abs_diff
        thrust_sat = lo if thrust < lo else (hi if thrust > hi else thrust)
        # anti-windup: integrate unless pushing further into saturation
        if not ((thrust > hi and e_u > 0.0) or (thrust < lo and e_u < 0.0)):
            i_u = self._i_u + c.speed_ki * e_u * dt
            lim_u = c.speed_integral_limit
            self._i_u = -lim_u if i_u < -lim_u else (lim_u if i_u > lim_u else i_u)
        t_port = 0.5 * (thrust_sat - diff)
        t_stbd = 0.5 * (thrust_sat + diff)
        # inverse propeller law (motor_command_for_thrust), inlined; |T| is within limits
        out = ActuatorCommand(
            math.sqrt(t_port / t_fwd) if t_port >= 0.0 else -math.sqrt(-t_port / t_rev),
            math.sqrt(t_stbd / t_fwd) if t_stbd >= 0.0 else -math.sqrt(-t_stbd / t_rev),
            delta,
        )
        self.output = out
        self.telemetry = (
            t,
            vx_c,
            vy_c,
            psi_d,
            e_psi,
            speed_ref,
            u,
            n_d,
            thrust_sat,
            out.port,
            out.starboard,
            delta,
            mode,
        )
        return out
