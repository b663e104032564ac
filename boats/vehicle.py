"""Simulated vehicles: the project's hulls with a model of an ArduPilot Rover autopilot.

:class:`VehicleFleet` builds the project's :class:`~hqp_caging.sim.Simulation`
for the boats of a scenario (same environment, sensors and seeds as
:func:`hqp_caging.app.runner.run_mission`), all in one world so that a rope or
object coupling can join them, and puts an :class:`Autopilot` on each hull.
Both the in-process :class:`~boats.sim_driver.SimDriver` and the MAVLink
vehicle simulator (:mod:`boats.vehicle_sim`) drive these vehicles, so the two
paths see the same vehicle behaviour.

The :class:`Autopilot` models what the node relies on in ArduPilot Rover
(FRAME_CLASS = 2 boat, skid steering plus a rudder):

* arming: refused without a 3D GPS fix (pre-arm check), or while the
  estimate is stale; disarmed motors give no thrust;
* modes: ``MANUAL`` (throttle and steering inputs through the skid-steering
  mixer, :func:`~boats.driver.mix_throttle_steering`), ``GUIDED`` (velocity
  and heading targets; the autopilot closes the heading and speed loops,
  modelled by the project's own :class:`~hqp_caging.control.lowlevel.LowLevelController`
  on the autopilot's state estimate), ``HOLD`` (motors stop, the boat drifts);
  any other Rover mode is accepted and behaves as ``HOLD``;
* GUIDED target timeout: a velocity target older than 3 s stops the boat
  (Rover's fixed guided timeout);
* RC override timeout (``RC_OVERRIDE_TIME``, 3 s): without fresh manual
  input the throttle failsafe switches to ``HOLD``;
* GCS failsafe (Rover ``FS_GCS_ENABLE`` = 1, ``FS_TIMEOUT`` = 5 s,
  ``FS_ACTION`` = 2 Hold): once a companion/GCS heartbeat has been heard,
  losing it for 5 s while armed in ``GUIDED`` or ``MANUAL`` switches to ``HOLD``.

The autopilot's state estimate is the project's estimator (GPS 2 Hz, compass,
IMU): it plays the EKF, and the telemetry reports it. Every status text is
kept with its time (:attr:`Autopilot.events`).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from boats.driver import GPS_FIX_3D, VehicleState, mix_throttle_steering
from boats.frames import ROVER_MODE_NAMES, enu_to_ned_velocity, enu_yaw_to_ned
from hqp_caging._types import FloatArray
from hqp_caging.app.builders import mission_seeds
from hqp_caging.app.runner import ObjectRig, scenario_environment
from hqp_caging.app.scenario import Scenario
from hqp_caging.control.lowlevel import EstimateLike, LowLevelConfig, LowLevelController, Mode
from hqp_caging.interfaces.actuation import ActuatorCommand
from hqp_caging.interfaces.geodesy import GeoOrigin
from hqp_caging.interfaces.geometry import compass_deg_to_yaw
from hqp_caging.sim.sensors import CompassConfig, GpsConfig
from hqp_caging.sim.simulation import Boat, Simulation

__all__ = ["Autopilot", "AutopilotConfig", "StatusText", "VehicleFleet"]

_NAN = math.nan
#: Boot time of each vehicle before the simulation's t = 0 [s] (they did not boot together).
BOOT_OFFSETS_S = {"port": 12.3, "starboard": 47.9}
#: MAVLink system id of each vehicle.
SYSIDS = {"port": 1, "starboard": 2}


@dataclass(frozen=True)
class AutopilotConfig:
    """Autopilot parameters of the model (ArduPilot names in brackets).

    Attributes:
        guided_timeout_s: GUIDED velocity target lifetime [s] (Rover: 3 s, fixed).
        override_timeout_s: manual-input lifetime [s] (``RC_OVERRIDE_TIME``).
        gcs_timeout_s: companion heartbeat timeout [s] (Rover ``FS_TIMEOUT``).
        gcs_failsafe: enable the GCS failsafe (``FS_GCS_ENABLE``, action Hold).
        speed_max: largest GUIDED speed [m/s] (``WP_SPEED``).
    """

    guided_timeout_s: float = 3.0
    override_timeout_s: float = 3.0
    gcs_timeout_s: float = 5.0
    gcs_failsafe: bool = True
    speed_max: float = 1.5


@dataclass(frozen=True)
class StatusText:
    """An autopilot message (MAVLink STATUSTEXT).

    Attributes:
        t: simulation time [s].
        severity: MAV_SEVERITY (0 emergency ... 6 info).
        text: the message (at most 50 characters on the wire).
    """

    t: float
    severity: int
    text: str


class Autopilot(LowLevelController):
    """ArduPilot Rover model on one hull (see the module docstring).

    It is the hull's low-level controller in the simulation: the boat's
    10 Hz control layer calls :meth:`update`.

    Args:
        boat: the simulated boat.
        sysid: MAVLink system id.
        config: autopilot parameters.
    """

    def __init__(self, boat: Boat, sysid: int, config: AutopilotConfig | None = None) -> None:
        self.ap = config or AutopilotConfig()
        super().__init__(
            boat.vessel.params,
            LowLevelConfig(command_timeout=self.ap.guided_timeout_s, max_speed=self.ap.speed_max),
            name=f"{boat.name}.autopilot",
        )
        self.boat = boat
        self.sysid = sysid
        self.mode = "MANUAL"
        self.armed = False
        self.manual = (0.0, 0.0)
        self.t_manual = -math.inf
        self.t_gcs = -math.inf
        self.t_target = -math.inf
        self.last_fix_t = -math.inf
        self.events: list[StatusText] = []
        self.outbox: list[StatusText] = []
        self._timeout_reported = False

    # ---------------------------------------------------------------- inputs
    def say(self, t: float, text: str, severity: int = 6) -> None:
        """Record (and queue for sending) a status text."""
        st = StatusText(t, severity, text[:50])
        self.events.append(st)
        self.outbox.append(st)

    def gps_fix(self, t: float) -> int:
        """GPS fix type at ``t`` [s]: 3 (3D) or 1 (none, during an outage)."""
        gps = self.boat.gps
        return 1 if gps is not None and gps.in_outage(t) else GPS_FIX_3D

    def arm(self, t: float, arm: bool, force: bool = False) -> tuple[bool, str]:
        """Arm or disarm at ``t`` [s]; returns (accepted, reason)."""
        if not arm:
            if self.armed:
                self.armed = False
                self.say(t, "Disarming motors")
            return True, "disarmed"
        if self.armed:
            return True, "already armed"
        if not force:
            if self.gps_fix(t) < GPS_FIX_3D:
                self.say(t, "PreArm: GPS 1: Bad fix", 3)
                return False, "PreArm: GPS 1: Bad fix"
            if self.boat.estimate.stale:
                self.say(t, "PreArm: EKF not healthy", 3)
                return False, "PreArm: EKF not healthy"
        self.armed = True
        self.say(t, "Arming motors")
        return True, "armed"

    def set_mode(self, t: float, number: int) -> tuple[bool, str]:
        """Switch to the Rover mode ``number`` at ``t`` [s]; returns (accepted, reason)."""
        name = ROVER_MODE_NAMES.get(number)
        if name is None or name == "INITIALISING":
            return False, f"unknown mode {number}"
        if name == "GUIDED" and self.gps_fix(t) < GPS_FIX_3D:
            self.say(t, "Mode change to GUIDED failed: requires position", 3)
            return False, "requires position"
        if name != self.mode:
            self.mode = name
            self._have_cmd = False  # a new GUIDED session starts without a target
            self._timeout_reported = False
            self.reset()
            self.say(t, f"Mode {name}")
        return True, name

    def velocity_target(
        self, t: float, v_north: float, v_east: float, yaw_ned: float | None
    ) -> bool:
        """A GUIDED velocity target (NED) [m/s], with the heading [rad, NED] it implies.

        Speed is |v| capped at ``speed_max``; the course is the yaw when given
        (ArduPilot's velocity-and-yaw target), else atan2(v_east, v_north).
        Ignored (False) unless armed in GUIDED.
        """
        if not (self.armed and self.mode == "GUIDED"):
            return False
        values = (v_north, v_east) if yaw_ned is None else (v_north, v_east, yaw_ned)
        if not all(math.isfinite(v) for v in values):
            return False
        speed = min(math.hypot(v_north, v_east), self.ap.speed_max)
        course_ned = math.atan2(v_east, v_north) if yaw_ned is None else yaw_ned
        psi = compass_deg_to_yaw(math.degrees(course_ned))
        self.t_target = t
        self._timeout_reported = False
        return self.set_command(t, speed * math.cos(psi), speed * math.sin(psi))

    def manual_input(self, t: float, throttle: float, steering: float) -> bool:
        """Throttle and steering override in [-1, 1] at ``t`` [s] (used in MANUAL)."""
        if not (math.isfinite(throttle) and math.isfinite(steering)):
            return False
        self.manual = (max(-1.0, min(1.0, throttle)), max(-1.0, min(1.0, steering)))
        self.t_manual = t
        return True

    def release_manual(self) -> None:
        """Release the override (input back to the RC receiver: none here)."""
        self.manual = (0.0, 0.0)
        self.t_manual = -math.inf

    def gcs_heartbeat(self, t: float) -> None:
        """A companion/GCS heartbeat was heard at ``t`` [s]."""
        self.t_gcs = t

    # ---------------------------------------------------------------- output
    def _failsafes(self, t: float) -> None:
        ap = self.ap
        if not self.armed or self.mode not in ("GUIDED", "MANUAL"):
            return
        if ap.gcs_failsafe and self.t_gcs > -math.inf and t - self.t_gcs > ap.gcs_timeout_s:
            self.mode = "HOLD"
            self.say(t, "GCS Failsafe: HOLD", 2)
        elif (
            self.mode == "MANUAL"
            and self.t_manual > -math.inf
            and t - self.t_manual > ap.override_timeout_s
        ):
            self.mode = "HOLD"
            self.release_manual()
            self.say(t, "Radio Failsafe: RC override timeout, HOLD", 2)

    def update(self, t: float, estimate: EstimateLike) -> ActuatorCommand:
        """The 10 Hz control layer: actuators at ``t`` [s] by mode (see the module docstring)."""
        if self.gps_fix(t) >= GPS_FIX_3D:
            self.last_fix_t = t
        self._failsafes(t)
        if not self.armed:
            return self._stop(t, Mode.STOP_ZERO)
        if self.mode == "GUIDED":
            out = super().update(t, estimate)
            timed_out = self.telemetry[-1] == Mode.STOP_NO_COMMAND and self.t_target > -math.inf
            if timed_out and not self._timeout_reported:
                self._timeout_reported = True
                self.say(t, "Guided: target timeout, stopping", 4)
            return out
        if self.mode == "MANUAL":
            if self.t_manual == -math.inf:
                return self._stop(t, Mode.STOP_NO_COMMAND)
            out = mix_throttle_steering(*self.manual, self.params.rudder_max_angle)
            self.output = out
            self.telemetry = (t, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, *out, Mode.RUN)
            return out
        return self._stop(t, Mode.STOP_ZERO)

    def throttle_pct(self) -> float:
        """Mean motor command [%] (VFR_HUD.throttle)."""
        return 50.0 * (self.output.port + self.output.starboard)

    def vehicle_state(self, t: float, unix0: float, origin: GeoOrigin) -> VehicleState:
        """Telemetry at ``t`` [s] in MAVLink conventions (from the autopilot's estimate).

        The estimator updates at 10 Hz; like ArduPilot's EKF output predictor,
        the reported state is its last update moved forward to ``t`` with its
        velocity and yaw rate (at most 0.5 s), and is stamped ``t``.
        """
        est = self.boat.estimate
        lag = min(max(t - est.t, 0.0), 0.5)
        x, y, psi = est.x + est.vx * lag, est.y + est.vy * lag, est.psi + est.r * lag
        lat, lon = origin.to_geodetic(x, y)
        v_north, v_east = enu_to_ned_velocity(est.vx, est.vy)
        fix = self.gps_fix(t)
        stamp = unix0 + t
        return VehicleState(
            time_s=unix0 + t,
            lat=lat,
            lon=lon,
            v_north=v_north,
            v_east=v_east,
            position_time_s=stamp,
            yaw_ned=enu_yaw_to_ned(psi),
            yaw_rate_ned=-est.r,
            attitude_time_s=stamp,
            gps_fix=fix,
            gps_fix_time_s=unix0 + (t if fix >= GPS_FIX_3D else self.last_fix_t),
            groundspeed=math.hypot(est.vx, est.vy),
            throttle_pct=self.throttle_pct(),
            armed=self.armed,
            mode=self.mode,
        )


class VehicleFleet:
    """The boats of a scenario, simulated together, each with an :class:`Autopilot`.

    With the scenario's rope (``[rope] enabled``, both boats) the fleet also
    simulates the rope and the floating object (:class:`~hqp_caging.app.runner.ObjectRig`,
    seeded as ``run_mission``'s), and the object's GPS-puck reports become
    :attr:`target_report` (relayed to the nodes as MAVLink FOLLOW_TARGET). The
    rope feed-forward is off: an ArduPilot autopilot has no load-cell input.

    Args:
        scenario: the scenario (start poses, environment, sensors).
        roles: which boats to create.
        seed: seed of sensor noise and environment (as ``run_mission``'s).
        autopilot: autopilot parameters.
        unix0: Unix time of simulation time 0 [s] (default: now, whole seconds).
    """

    def __init__(
        self,
        scenario: Scenario,
        roles: Sequence[str] = ("port", "starboard"),
        seed: int = 0,
        autopilot: AutopilotConfig | None = None,
        unix0: float | None = None,
    ) -> None:
        self.scenario = scenario
        self.origin = scenario.geo_origin
        self.unix0 = float(math.floor(time.time())) if unix0 is None else unix0
        mc = scenario.mission
        sim_seed, _, target_seed = mission_seeds(seed)
        self.sim = Simulation(
            dt=mc.dt,
            environment=scenario_environment(scenario, seed),
            seed=int(sim_seed.generate_state(1)[0]),
            control_rate_hz=mc.control_rate_hz,
            estimator_rate_hz=mc.control_rate_hz,
        )
        sens = scenario.sensors
        gps = GpsConfig(
            sigma=sens.gps_noise_m,
            latency=sens.gps_latency_s,
            dropout_probability=sens.gps_dropout,
        )
        compass = CompassConfig(sigma_deg=sens.compass_noise_deg)
        self.vehicles: dict[str, Autopilot] = {}
        for role in roles:
            pose = scenario.port if role == "port" else scenario.starboard
            x, y = scenario.local(pose)
            boat = self.sim.add_boat(
                role,
                (x, y, compass_deg_to_yaw(pose.heading_deg)),
                gps=gps,
                compass=compass,
                controller=LowLevelController.factory(),
            )
            ap = Autopilot(boat, SYSIDS[role], autopilot)
            boat.controller = ap
            self.vehicles[role] = ap
        #: Latest object report ``(seq, t [s, sim], x [m], y [m])`` (None: none yet).
        self.target_report: tuple[int, float, float, float] | None = None
        self.rig: ObjectRig | None = None
        if scenario.rope.enabled and set(roles) == {"port", "starboard"}:
            self.rig = ObjectRig(
                scenario,
                self.sim,
                scenario.local(scenario.target),
                target_seed,
                self._on_target,
                feedforward=False,
            )
        self.lock = threading.RLock()
        self._wall0: float | None = None
        self._t_wall0 = 0.0

    def _on_target(self, x: float, y: float, t: float) -> None:
        seq = self.target_report[0] + 1 if self.target_report is not None else 1
        self.target_report = (seq, t, x, y)

    @property
    def t(self) -> float:
        """Simulation time [s]."""
        return self.sim.t

    @property
    def dt(self) -> float:
        """Dynamics step [s]."""
        return self.sim.world.dt

    def boot_ms(self, role: str, t: float | None = None) -> int:
        """Vehicle ``role``'s time since boot at ``t`` (default: now) [ms]."""
        tt = self.t if t is None else t
        return round((tt + BOOT_OFFSETS_S.get(role, 0.0)) * 1000.0)

    def step(self) -> None:
        """Advance one dynamics step."""
        with self.lock:
            self.sim.run(self.dt)

    def advance_to(self, t: float) -> None:
        """Advance by whole steps while the next step ends at or before ``t`` [s]."""
        with self.lock:
            end = t - self.t
            steps = math.floor(end / self.dt + 1e-5)  # Unix-time rounding
            if steps > 0:
                self.sim.run(steps * self.dt)

    def paced_time(self, speedup: float) -> float:
        """Simulation time the wall clock allows at ``speedup`` (first call starts the clock)."""
        now = time.monotonic()
        if self._wall0 is None:
            self._wall0, self._t_wall0 = now, self.t
        return self._t_wall0 + speedup * (now - self._wall0)

    def state(self, role: str) -> VehicleState:
        """Telemetry of vehicle ``role`` now."""
        return self.vehicles[role].vehicle_state(self.t, self.unix0, self.origin)

    def gps_outage(self, role: str, t0: float, t1: float) -> None:
        """Schedule a GPS outage [t0, t1) [s] on vehicle ``role``."""
        gps = self.vehicles[role].boat.gps
        if gps is not None:
            gps.config = replace(gps.config, outages=(*gps.config.outages, (t0, t1)))

    def truth(self, role: str) -> FloatArray:
        """True states of vehicle ``role`` (columns ``TRUTH_COLUMNS``)."""
        return self.sim.series(f"{role}.truth").array()

    def object_series(self) -> dict[str, FloatArray]:
        """The rope's record and node snapshots (``"rope"``, ``"rope_nodes"``; empty without)."""
        return {} if self.rig is None else self.rig.series()

    def events(self) -> list[dict[str, Any]]:
        """Every status text of every vehicle, in time order."""
        rows = [
            {"t": round(e.t, 3), "vehicle": role, "severity": e.severity, "text": e.text}
            for role, ap in self.vehicles.items()
            for e in ap.events
        ]
        return sorted(rows, key=lambda r: (r["t"], r["vehicle"]))
