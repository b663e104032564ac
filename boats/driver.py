"""One driver interface for the on-board node: read the vehicle, command it.

A :class:`Driver` hides whether the boat is simulated in-process
(:class:`boats.sim_driver.SimDriver`) or an ArduPilot Rover reached over
MAVLink (:class:`boats.mavlink_driver.MavlinkDriver`). Both report the vehicle
in the MAVLink conventions (:class:`VehicleState`: geodetic position, NED
velocity, NED yaw) and the node converts at one place
(:func:`estimate_from_state`) into the project's local ENU
:class:`~hqp_caging.sim.estimator.StateEstimate`.

Time. The node runs on the *vehicle clock*: :meth:`Driver.now` is the
vehicle's Unix time [s] (ArduPilot's ``SYSTEM_TIME``, GPS-disciplined, so two
boats share it; the MAVLink vehicle simulator makes it run ``speedup`` times
faster than the wall clock). :meth:`Driver.wait` blocks until the vehicle
clock reaches a time, or a wall-clock bound passes, so the node's layers run
at their rates in vehicle time whatever the speed-up.

Commands. Two ways, chosen in the configuration (:class:`CommandMode`):

* ``setpoint``: a velocity and heading setpoint (GUIDED), the autopilot closes
  the heading and speed loops;
* ``manual_control`` / ``rc_override``: the project's own low-level loop
  (:class:`~hqp_caging.control.lowlevel.LowLevelController`) computes thrusters and
  rudder; the driver sends throttle and steering (:func:`throttle_steering`),
  the way ArduPilot Rover's skid-steering mixer takes them (MANUAL mode).
"""

from __future__ import annotations

import enum
import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from boats.frames import ned_to_enu_velocity, ned_yaw_to_enu
from hqp_caging.interfaces.actuation import ActuatorCommand
from hqp_caging.interfaces.estimate import StateEstimate
from hqp_caging.interfaces.geodesy import GeoOrigin

__all__ = [
    "CommandEvent",
    "CommandMode",
    "Driver",
    "Health",
    "TargetReport",
    "VehicleState",
    "estimate_from_state",
    "mix_throttle_steering",
    "throttle_steering",
]

#: GPS_FIX_TYPE_3D_FIX: the least fix the node treats as a position.
GPS_FIX_3D = 3
#: Largest latency compensation of the own telemetry [s].
EXTRAPOLATION_S = 0.5


class CommandMode(enum.Enum):
    """How the node commands the boat."""

    SETPOINT = "setpoint"
    MANUAL_CONTROL = "manual_control"
    RC_OVERRIDE = "rc_override"

    @property
    def autopilot_mode(self) -> str:
        """The Rover mode this command path needs."""
        return "GUIDED" if self is CommandMode.SETPOINT else "MANUAL"


@dataclass(frozen=True)
class VehicleState:
    """The vehicle's latest telemetry, in MAVLink conventions.

    Attributes:
        time_s: vehicle clock when this snapshot was taken [s, Unix].
        lat: latitude [deg] (GLOBAL_POSITION_INT).
        lon: longitude [deg].
        v_north: velocity north [m/s].
        v_east: velocity east [m/s].
        position_time_s: vehicle clock of the position sample [s] (-inf if none).
        yaw_ned: heading [rad, clockwise from north] (ATTITUDE).
        yaw_rate_ned: yaw rate [rad/s, positive clockwise].
        attitude_time_s: vehicle clock of the attitude sample [s] (-inf if none).
        gps_fix: GPS fix type (0-1 none, 2 2D, 3 3D, ...) (GPS_RAW_INT).
        gps_fix_time_s: vehicle clock of the last sample with a 3D fix [s] (-inf if none).
        groundspeed: speed over ground [m/s] (VFR_HUD).
        throttle_pct: throttle [%] (VFR_HUD).
        armed: motors armed (HEARTBEAT).
        mode: Rover mode name (HEARTBEAT).
    """

    time_s: float
    lat: float = math.nan
    lon: float = math.nan
    v_north: float = math.nan
    v_east: float = math.nan
    position_time_s: float = -math.inf
    yaw_ned: float = math.nan
    yaw_rate_ned: float = 0.0
    attitude_time_s: float = -math.inf
    gps_fix: int = 0
    gps_fix_time_s: float = -math.inf
    groundspeed: float = math.nan
    throttle_pct: float = math.nan
    armed: bool = False
    mode: str = "UNKNOWN"

    @property
    def has_position(self) -> bool:
        """Position and heading have been received."""
        return math.isfinite(self.lat) and math.isfinite(self.yaw_ned)


@dataclass(frozen=True)
class TargetReport:
    """A report of the floating object's position (MAVLink ``FOLLOW_TARGET``).

    The object carries a GPS puck (the paper's "known position"); a tracker,
    the ground station or, in the rehearsal, the vehicle simulator relays its
    fixes to each boat as FOLLOW_TARGET messages.

    Attributes:
        seq: reports received so far (1 for the first); a new number is a new report.
        time_s: vehicle clock when it was received [s, Unix].
        lat: latitude [deg].
        lon: longitude [deg].
    """

    seq: int
    time_s: float
    lat: float
    lon: float


@dataclass(frozen=True)
class Health:
    """What the driver knows of its connection.

    Attributes:
        connected: a heartbeat has been received since :meth:`Driver.open`.
        link_age_s: vehicle time since the last message from the autopilot [s],
            measured on the wall clock times the observed clock rate.
        clock_rate: observed vehicle seconds per wall second (the speed-up).
        gps_lost_s: age of the last GPS sample with a 3D fix [s, vehicle time], whatever
            else arrives (a GPS stream that stops ages it as a lost fix does).
        messages: messages received.
        rejected: messages rejected (bad CRC, bad or missing signature, ...).
        notes: last status texts from the autopilot.
        rejected_by: rejections by reason.
    """

    connected: bool
    link_age_s: float
    clock_rate: float
    gps_lost_s: float
    messages: int = 0
    rejected: int = 0
    notes: tuple[str, ...] = field(default_factory=tuple)
    rejected_by: dict[str, int] = field(default_factory=dict)


@dataclass(frozen=True)
class CommandEvent:
    """The outcome of a command sent without waiting (:meth:`Driver.request_mode`, ...).

    Attributes:
        command: what was asked, e.g. ``"set_mode(HOLD)"`` or ``"disarm"``.
        outcome: ``"accepted"``, ``"refused"`` or ``"no_ack"`` (no acknowledgement
            after the retries).
        detail: the autopilot's result or a reason.
    """

    command: str
    outcome: str
    detail: str = ""


class Driver(ABC):
    """Read a vehicle and command it (see the module docstring)."""

    #: Human-readable description (URL).
    name: str = "driver"

    @property
    def paced(self) -> bool:
        """Whether the vehicle clock runs on while the node computes (a real or paced vehicle).

        True for every vehicle but an unpaced in-process simulation, whose
        clock moves only when the node waits.
        """
        return True

    @abstractmethod
    def open(self, timeout_s: float, cancel: Callable[[], bool] | None = None) -> None:
        """Connect, wait for the heartbeat and for telemetry.

        Args:
            timeout_s: wall-clock bound [s].
            cancel: polled while waiting; True gives up at once (a signal).

        Raises:
            DriverError: nothing heard in time, or cancelled.
        """

    @abstractmethod
    def now(self) -> float:
        """The vehicle clock [s, Unix]; monotone, advances between messages."""

    @abstractmethod
    def wait(self, until: float, max_wall_s: float, also: Sequence[int] = ()) -> float:
        """Process incoming data until the vehicle clock reaches ``until`` [s, Unix].

        Args:
            until: vehicle time to wait for [s, Unix].
            max_wall_s: return after this wall time at the latest [s].
            also: file descriptors that end the wait when readable (the peer link).

        Returns:
            :meth:`now`.
        """

    @abstractmethod
    def state(self) -> VehicleState:
        """Latest telemetry."""

    @abstractmethod
    def health(self) -> Health:
        """Connection health."""

    def target(self) -> TargetReport | None:
        """Latest report of the object's position (None: none yet, or no target source)."""
        return None

    @abstractmethod
    def set_mode(self, mode: str, timeout_s: float = 5.0) -> None:
        """Switch the autopilot to a Rover mode (``"GUIDED"``, ``"MANUAL"``, ``"HOLD"``).

        Raises:
            DriverError: refused or not confirmed within ``timeout_s`` (wall) [s].
        """

    @abstractmethod
    def arm(self, arm: bool = True, timeout_s: float = 5.0) -> None:
        """Arm (or disarm) the motors.

        Raises:
            DriverError: refused or not confirmed within ``timeout_s`` (wall) [s].
        """

    @abstractmethod
    def request_mode(self, mode: str) -> None:
        """Ask for a Rover mode without waiting; the outcome comes as a :class:`CommandEvent`."""

    @abstractmethod
    def request_arm(self, arm: bool) -> None:
        """Ask to arm or disarm without waiting; the outcome comes as a :class:`CommandEvent`."""

    def command_events(self) -> list[CommandEvent]:
        """Outcomes of the commands sent without waiting since the last call."""
        return []

    def pending_commands(self) -> int:
        """Commands sent without waiting whose outcome is not known yet."""
        return 0

    @abstractmethod
    def send_velocity(self, vx: float, vy: float, heading: float) -> None:
        """Velocity setpoint (GUIDED): world velocity (vx east, vy north) [m/s].

        Args:
            vx: east velocity [m/s].
            vy: north velocity [m/s].
            heading: ENU yaw to hold when the speed is zero [rad] (a skid-steer
                Rover would otherwise pivot toward the yaw of a zero vector, north).
        """

    @abstractmethod
    def send_actuators(self, cmd: ActuatorCommand) -> None:
        """Thrusters and rudder from the project's low-level loop, as throttle and steering."""

    @abstractmethod
    def stop(self) -> None:
        """Stop the boat now: zero command, then ask for HOLD (never blocks, never raises)."""

    @abstractmethod
    def close(self) -> None:
        """Release the connection (after :meth:`stop`)."""


def estimate_from_state(
    state: VehicleState,
    origin: GeoOrigin,
    t: float,
    epoch: float,
    stale_after_s: float = 2.0,
    max_extrapolation_s: float = EXTRAPOLATION_S,
) -> StateEstimate:
    """The node's own :class:`StateEstimate` (local ENU) from the autopilot's telemetry.

    The telemetry is older than ``t`` (the autopilot's estimate of its last
    update, then the link): position and heading are moved forward to ``t``
    with the reported velocity and yaw rate, by at most
    ``max_extrapolation_s``. Without this, a 0.1 s lag alone slowed the
    simulator's approach phase by about a quarter
    (``experiments/rehearsal_latency.py``).

    Args:
        state: latest telemetry.
        origin: local frame origin.
        t: node time of the estimate [s] (vehicle clock minus ``epoch``).
        epoch: Unix time of node time 0 [s].
        stale_after_s: the estimate is stale when the last position with a 3D
            fix, or the last attitude, is older than this [s].
        max_extrapolation_s: largest latency compensation [s].

    Returns:
        The estimate; ``position_age`` counts from the last position sample
        taken with a 3D fix, so a lost fix ages the position even while the
        autopilot dead-reckons.
    """
    if not state.has_position:
        nan = math.nan
        return StateEstimate(t, nan, nan, nan, nan, nan, nan, math.inf, math.inf, True)
    x, y = origin.to_local(state.lat, state.lon)
    vx, vy = ned_to_enu_velocity(state.v_north, state.v_east)
    r = -state.yaw_rate_ned
    now = epoch + t
    lag = min(max(now - state.position_time_s, 0.0), max_extrapolation_s)
    if math.isfinite(vx) and math.isfinite(vy):
        x, y = x + vx * lag, y + vy * lag
    lag = min(max(now - state.attitude_time_s, 0.0), max_extrapolation_s)
    psi = ned_yaw_to_enu(state.yaw_ned + state.yaw_rate_ned * lag)
    fix_t = min(state.position_time_s, state.gps_fix_time_s)
    position_age = max(now - fix_t, 0.0)
    heading_age = max(now - state.attitude_time_s, 0.0)
    stale = position_age > stale_after_s or heading_age > stale_after_s
    return StateEstimate(t, x, y, psi, vx, vy, r, position_age, heading_age, stale)


def throttle_steering(cmd: ActuatorCommand, rudder_max: float) -> tuple[float, float]:
    """Low-level loop output -> Rover (throttle, steering), each in [-1, 1].

    ArduPilot Rover takes one throttle and one steering input; on a skid-steer
    boat with a rudder it drives the rudder (``GroundSteering``) and the
    differential thrust (``ThrottleLeft``/``ThrottleRight``) from the same
    steering (:func:`mix_throttle_steering`). The common-mode motor command is
    the throttle; the steering is the differential part plus the rudder
    demand as a fraction of full rudder (steering > 0 turns to starboard).
    With the rudder in use the autopilot adds differential thrust in the same
    sense, so the boat gets somewhat more yaw moment than the loop asked for.

    Args:
        cmd: port/starboard motor commands [-1, 1] and rudder angle [rad] (> 0 to port).
        rudder_max: full rudder [rad].
    """
    throttle = 0.5 * (cmd.port + cmd.starboard)
    steering = 0.5 * (cmd.port - cmd.starboard) - cmd.rudder / rudder_max
    return max(-1.0, min(1.0, throttle)), max(-1.0, min(1.0, steering))


def mix_throttle_steering(throttle: float, steering: float, rudder_max: float) -> ActuatorCommand:
    """Rover's skid-steering mixer (model): (throttle, steering) -> motors and rudder.

    left = throttle + steering, right = throttle - steering; when a motor
    would exceed full power the throttle is reduced so that the steering is
    kept (steering priority); the rudder follows the steering.

    Args:
        throttle: [-1, 1].
        steering: [-1, 1], > 0 turns to starboard.
        rudder_max: full rudder [rad].
    """
    throttle = max(-1.0, min(1.0, throttle))
    steering = max(-1.0, min(1.0, steering))
    excess = abs(throttle) + abs(steering) - 1.0
    if excess > 0.0:
        throttle = math.copysign(max(abs(throttle) - excess, 0.0), throttle)
    return ActuatorCommand(throttle + steering, throttle - steering, -steering * rudder_max)
