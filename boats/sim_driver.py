"""In-process driver: the node drives a simulated vehicle of a :class:`VehicleFleet` directly.

No MAVLink: commands and telemetry go through the same
:class:`~boats.vehicle.Autopilot` model and the same conversions as in the
MAVLink vehicle simulator, so a node behaves alike on both. The vehicle
clock is the fleet's simulation time plus its Unix epoch; :meth:`SimDriver.wait`
advances the simulation, paced at ``speedup`` times the wall clock
(``math.inf``: as fast as possible). Several drivers may share one fleet (one
per boat, e.g. from threads); the fleet's clock is shared.

``--driver sim`` on the command line builds a fleet with the node's own boat
only, at real time by default (``sim:speedup=K`` for another pace). Two such
nodes in two processes agree on time only at ``speedup = 1`` (each fleet
starts its clock at its own launch); use the MAVLink vehicle simulator to
rehearse faster than real time.
"""

from __future__ import annotations

import math
import select
import time
from collections.abc import Callable, Sequence

from boats.driver import (
    CommandEvent,
    CommandMode,
    Driver,
    Health,
    TargetReport,
    VehicleState,
    throttle_steering,
)
from boats.errors import DriverError
from boats.frames import enu_to_ned_velocity, enu_yaw_to_ned, rover_mode_number
from boats.vehicle import VehicleFleet
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.actuation import ActuatorCommand

__all__ = ["SimDriver", "parse_sim_url"]


def parse_sim_url(url: str) -> float:
    """``sim`` or ``sim:speedup=K`` -> K (1.0 by default; ``inf`` allowed).

    Raises:
        ConfigError: for any other form.
    """
    if url == "sim":
        return 1.0
    head, _, opts = url.partition(":")
    key, _, value = opts.partition("=")
    try:
        speedup = float(value)
    except ValueError:
        speedup = math.nan
    if head != "sim" or key != "speedup" or not speedup > 0.0:
        raise ConfigError("--driver", url, "expected 'sim' or 'sim:speedup=K' with K > 0")
    return speedup


class SimDriver(Driver):
    """Driver of vehicle ``role`` of ``fleet`` (see the module docstring).

    Args:
        fleet: the simulated vehicles.
        role: which vehicle.
        command_mode: how commands are sent (selects the throttle/steering path).
        speedup: vehicle seconds per wall second (``math.inf``: unpaced).
    """

    def __init__(
        self,
        fleet: VehicleFleet,
        role: str,
        command_mode: CommandMode = CommandMode.SETPOINT,
        speedup: float = 1.0,
    ) -> None:
        self.fleet = fleet
        self.role = role
        self.vehicle = fleet.vehicles[role]
        self.command_mode = command_mode
        self.speedup = speedup
        self.name = f"sim:{role}" + ("" if speedup == 1.0 else f"@{speedup:g}x")
        self.connected = False
        #: Vehicle time after which the driver hears nothing (link-loss tests) [s, sim].
        self.cut_after: float | None = None
        self._frozen: VehicleState | None = None
        self._events: list[CommandEvent] = []

    # ------------------------------------------------------------------ clock
    @property
    def paced(self) -> bool:
        """False when unpaced (``speedup`` infinite): the fleet moves only in :meth:`wait`."""
        return not math.isinf(self.speedup)

    def _t(self) -> float:
        return self.fleet.t

    def open(self, timeout_s: float, cancel: Callable[[], bool] | None = None) -> None:
        """Nothing to connect; the vehicle is there."""
        self.connected = True
        self.vehicle.gcs_heartbeat(self._t())

    def now(self) -> float:
        """Fleet time as Unix time [s]."""
        return self.fleet.unix0 + self._t()

    def wait(self, until: float, max_wall_s: float, also: Sequence[int] = ()) -> float:
        """Step the fleet until its clock reaches ``until`` [s, Unix], paced.

        The clock moves in whole steps, so it may pass ``until`` by less than
        one step. Returns early after ``max_wall_s`` [s] or when a descriptor of
        ``also`` is readable.
        """
        target = until - self.fleet.unix0
        deadline = time.monotonic() + max_wall_s
        dt = self.fleet.dt
        while True:
            self._heard()
            t = self._t()
            now = time.monotonic()
            if t >= target - 1e-6 or now >= deadline:
                return self.now()
            nxt = t + dt
            if math.isinf(self.speedup) or self.fleet.paced_time(self.speedup) >= nxt - 1e-9:
                self.fleet.advance_to(nxt)  # one step at a time: the heartbeat goes on
                continue
            pause = (nxt - self.fleet.paced_time(self.speedup)) / self.speedup
            pause = max(0.0, min(deadline - now, pause))
            if also:
                ready, _, _ = select.select(list(also), [], [], pause)
                if ready:
                    return self.now()
            elif pause > 0.0:
                time.sleep(pause)

    def _heard(self) -> None:
        """Companion heartbeat to the vehicle (unless the link is cut)."""
        t = self._t()
        if self.cut_after is None or t < self.cut_after:
            self.vehicle.gcs_heartbeat(t)

    # -------------------------------------------------------------- telemetry
    def state(self) -> VehicleState:
        """Latest telemetry (frozen after a simulated link cut)."""
        if self.cut_after is not None and self._t() >= self.cut_after:
            if self._frozen is None:
                self._frozen = self.fleet.state(self.role)
            return self._frozen
        return self.fleet.state(self.role)

    def health(self) -> Health:
        """Connection health (link age from the simulated cut, if any)."""
        t = self._t()
        st = self.state()
        lost = max(self.now() - st.gps_fix_time_s, 0.0)  # age of the last 3D fix
        return Health(
            connected=self.connected,
            link_age_s=0.0 if self.cut_after is None else max(t - self.cut_after, 0.0),
            clock_rate=self.speedup,
            gps_lost_s=lost,
            notes=tuple(e.text for e in self.vehicle.events[-3:]),
        )

    def target(self) -> TargetReport | None:
        """The fleet's latest object report (None without a rope, or after a link cut)."""
        rep = self.fleet.target_report
        if rep is None or self._cut():
            return None
        seq, t, x, y = rep
        lat, lon = self.fleet.origin.to_geodetic(x, y)
        return TargetReport(seq, self.fleet.unix0 + t, lat, lon)

    def _cut(self) -> bool:
        return self.cut_after is not None and self._t() >= self.cut_after

    # --------------------------------------------------------------- commands
    def set_mode(self, mode: str, timeout_s: float = 5.0) -> None:
        """Switch the vehicle's mode.

        Raises:
            DriverError: refused or link cut.
        """
        if self._cut():
            raise DriverError("set_mode", "no answer from the vehicle")
        ok, reason = self.vehicle.set_mode(self._t(), rover_mode_number(mode))
        if not ok:
            raise DriverError("set_mode", f"{mode} refused: {reason}")

    def arm(self, arm: bool = True, timeout_s: float = 5.0) -> None:
        """Arm or disarm.

        Raises:
            DriverError: refused or link cut.
        """
        if self._cut():
            raise DriverError("arm", "no answer from the vehicle")
        ok, reason = self.vehicle.arm(self._t(), arm)
        if not ok:
            raise DriverError("arm", reason)

    def request_mode(self, mode: str) -> None:
        """Switch the vehicle's mode; the outcome is an event at once (no answer if cut)."""
        try:
            self.set_mode(mode)
            self._events.append(CommandEvent(f"set_mode({mode.upper()})", "accepted"))
        except DriverError as exc:
            outcome = "no_ack" if self._cut() else "refused"
            self._events.append(CommandEvent(f"set_mode({mode.upper()})", outcome, exc.reason))

    def request_arm(self, arm: bool) -> None:
        """Arm or disarm; the outcome is an event at once (no answer if cut)."""
        name = "arm" if arm else "disarm"
        try:
            self.arm(arm)
            self._events.append(CommandEvent(name, "accepted"))
        except DriverError as exc:
            outcome = "no_ack" if self._cut() else "refused"
            self._events.append(CommandEvent(name, outcome, exc.reason))

    def command_events(self) -> list[CommandEvent]:
        """Outcomes of :meth:`request_mode` / :meth:`request_arm` since the last call."""
        out, self._events = self._events, []
        return out

    def send_velocity(self, vx: float, vy: float, heading: float) -> None:
        """GUIDED velocity target; the yaw is the course, or ``heading`` when stopped."""
        if self._cut() or not (math.isfinite(vx) and math.isfinite(vy)):
            return
        v_north, v_east = enu_to_ned_velocity(vx, vy)
        yaw = math.atan2(v_east, v_north) if math.hypot(vx, vy) > 1e-3 else enu_yaw_to_ned(heading)
        self.vehicle.velocity_target(self._t(), v_north, v_east, yaw)

    def send_actuators(self, cmd: ActuatorCommand) -> None:
        """Throttle and steering override."""
        if self._cut():
            return
        thr, steer = throttle_steering(cmd, self.vehicle.params.rudder_max_angle)
        self.vehicle.manual_input(self._t(), thr, steer)

    def stop(self) -> None:
        """Zero command, then HOLD (best effort)."""
        if self._cut():
            return
        t = self._t()
        if self.command_mode is CommandMode.SETPOINT:
            st = self.fleet.state(self.role)
            self.vehicle.velocity_target(t, 0.0, 0.0, st.yaw_ned)
        else:
            self.vehicle.manual_input(t, 0.0, 0.0)
        self.vehicle.set_mode(t, rover_mode_number("HOLD"))
        self.vehicle.release_manual()

    def close(self) -> None:
        """Nothing to release."""
        self.connected = False
