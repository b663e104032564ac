"""Wiring: boats (hull + sensors + estimator + low-level controller) in one scheduled world.

A :class:`Simulation` owns a :class:`~hqp_caging.sim.world.World` and a
:class:`~hqp_caging.sim.scheduler.Scheduler`. :meth:`Simulation.add_boat`
creates one hull and registers its layers (defaults of the paper's Figure 7):

=====================  ========  ===========================================
layer                  rate      role
=====================  ========  ===========================================
``<name>.gps``         2 Hz      sampling: fix -> estimator inbox (latency)
``<name>.compass``     5 Hz      sampling: heading -> estimator inbox
``<name>.imu``         100 Hz    sampling: yaw rate, specific force (sums)
``<name>.truth``       1/dt      sampling: records the true state and actuators
``<name>.estimator``   10 Hz     boundary, :data:`Priority.ESTIMATOR`
``<name>.lowlevel``    10 Hz     boundary, :data:`Priority.CONTROL`
=====================  ========  ===========================================

The mission runner adds its own layers with :meth:`Simulation.add_layer`
(e.g. a supervisor + merger per boat at 1 Hz with ``priority=Priority.MISSION``,
which reads ``boat.estimate`` and calls ``boat.command(t, vx, vy)``), and
external forces either per hull (``external_force`` hook) or between hulls
(:meth:`Simulation.add_coupling`, integrated jointly with the hulls).

Randomness: one :class:`numpy.random.SeedSequence` from ``seed``; each boat
spawns one child per sensor, in the order boats are added, so a run is
reproducible and adding a boat does not change the noise of the others.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.estimate import StateEstimate
from hqp_caging.interfaces.hull import VesselParams
from hqp_caging.interfaces.loop import LoopFactory, VelocityLoop
from hqp_caging.sim.environment import Environment
from hqp_caging.sim.estimator import Estimator, EstimatorConfig, PerfectEstimator
from hqp_caging.sim.scheduler import LayerFn, Priority, Row, Scheduler, TimeSeries
from hqp_caging.sim.sensors import Compass, CompassConfig, Gps, GpsConfig, Imu, ImuConfig
from hqp_caging.sim.vessel import ExternalForce, Vessel
from hqp_caging.sim.world import DEFAULT_DT, Coupling, World

__all__ = ["TRUTH_COLUMNS", "Boat", "Simulation"]

#: Columns of the ``<name>.truth`` layer.
TRUTH_COLUMNS = (
    "t",
    "x",
    "y",
    "psi",
    "u",
    "v",
    "r",
    "motor_port",
    "motor_starboard",
    "rudder",
)


class Boat:
    """One simulated vessel and its on-board layers.

    Attributes:
        name: boat name (prefix of its layers).
        vessel: the hull.
        gps: GPS sensor, or None with a perfect estimator.
        compass: compass, or None with a perfect estimator.
        imu: IMU, or None with a perfect estimator.
        estimator: the estimator whose :attr:`estimate` the controller uses.
        controller: the low-level velocity loop, or None for a hull without one
            (its actuator command is then set directly with ``vessel.apply``).
    """

    def __init__(
        self,
        name: str,
        vessel: Vessel,
        estimator: Estimator | PerfectEstimator,
        controller: VelocityLoop | None,
        gps: Gps | None = None,
        compass: Compass | None = None,
        imu: Imu | None = None,
    ) -> None:
        self.name = name
        self.vessel = vessel
        self.estimator = estimator
        self.controller = controller
        self.gps = gps
        self.compass = compass
        self.imu = imu

    @property
    def loop(self) -> VelocityLoop:
        """The boat's velocity loop.

        Raises:
            ConfigError: if the boat was added without one.
        """
        if self.controller is None:
            raise ConfigError(f"{self.name}.controller", None, "this boat has no velocity loop")
        return self.controller

    @property
    def estimate(self) -> StateEstimate:
        """Latest state estimate (``.stale`` says whether its data are too old)."""
        return self.estimator.estimate

    def command(self, t: float, vx: float, vy: float) -> bool:
        """Give the low-level controller a world-frame velocity command (vx, vy) [m/s] at ``t`` [s].

        Returns:
            False if rejected (NaN/inf; logged, previous command held).

        Raises:
            ConfigError: if the boat was added without a velocity loop.
        """
        return self.loop.set_command(t, vx, vy)

    def estimator_layer(self, t: float) -> Row:
        """Scheduler layer: update the estimate at ``t`` [s]; the estimate is the row."""
        return self.estimator.update(t)

    def lowlevel_layer(self, t: float) -> Row:
        """Scheduler layer: run the controller at ``t`` [s] and hold its output on the hull."""
        loop = self.loop
        self.vessel.apply(loop.update(t, self.estimator.estimate))
        return loop.telemetry

    def truth_layer(self, t: float) -> Row:
        """Scheduler layer: the true state (dense output at ``t`` [s]) and actuator states."""
        x, y, psi, u, v, r = self.vessel.dense(t)
        vs = self.vessel
        return t, x, y, psi, u, v, r, vs.motor_port, vs.motor_starboard, vs.rudder


class Simulation:
    """Boats, world and scheduler together.

    Args:
        dt: dynamics step [s].
        integrator: integrator name (``"rk4"``, ``"heun"``, ``"euler"``).
        environment: current and wind (calm by default).
        seed: seed of all sensor noise.
        control_rate_hz: rate of the low-level controllers [Hz] (paper: 10).
        estimator_rate_hz: rate of the estimators [Hz] (the control rate).
        truth_rate_hz: rate of the truth recorders [Hz] (None: every step; 0: off).
        profile: time every layer (see :meth:`Scheduler.stats`).

    Raises:
        ConfigError: for an invalid step, integrator or rate.
    """

    def __init__(
        self,
        *,
        dt: float = DEFAULT_DT,
        integrator: str = "rk4",
        environment: Environment | None = None,
        seed: int | None = 0,
        control_rate_hz: float = 10.0,
        estimator_rate_hz: float = 10.0,
        truth_rate_hz: float | None = None,
        profile: bool = False,
    ) -> None:
        self.world = World(environment=environment, dt=dt, integrator=integrator)
        self.scheduler = Scheduler(self.world, profile=profile)
        self.control_rate_hz = control_rate_hz
        self.estimator_rate_hz = estimator_rate_hz
        self.truth_rate_hz = 1.0 / self.world.dt if truth_rate_hz is None else truth_rate_hz
        self._seed = np.random.SeedSequence(seed)
        self.boats: dict[str, Boat] = {}

    @property
    def t(self) -> float:
        """Current simulated time [s]."""
        return self.scheduler.t

    def add_boat(
        self,
        name: str,
        eta: Sequence[float] = (0.0, 0.0, 0.0),
        *,
        nu: Sequence[float] = (0.0, 0.0, 0.0),
        params: VesselParams | None = None,
        gps: GpsConfig | None = None,
        compass: CompassConfig | None = None,
        imu: ImuConfig | None = None,
        estimator: EstimatorConfig | None = None,
        controller: LoopFactory | None = None,
        perfect_state: bool = False,
        external_force: ExternalForce | None = None,
    ) -> Boat:
        """Create a boat at pose ``eta`` = (x [m], y [m], psi [rad]) and register its layers.

        Args:
            name: unique boat name, e.g. ``"port"``.
            eta: initial pose (ENU; psi CCW from east).
            nu: initial body velocity (u, v, r).
            params: hull coefficients (QBoat-I by default).
            gps: GPS configuration.
            compass: compass configuration.
            imu: IMU configuration.
            estimator: estimator configuration.
            controller: builds the boat's low-level velocity loop from its hull
                parameters (e.g. ``LowLevelController.factory(config)`` of
                :mod:`hqp_caging.control.lowlevel`); None: no loop, the hull
                keeps the actuator command given with ``boat.vessel.apply``.
            perfect_state: feed the controller the true state instead of sensors
                and estimator (no sensor layers are registered).
            external_force: per-hull force hook ``(t, eta, nu) -> (X, Y, N)``.

        Returns:
            The :class:`Boat`.
        """
        vessel = self.world.add_vessel(Vessel(name, params, eta, nu, external_force=external_force))
        seeds = self._seed.spawn(3)
        ctrl = None if controller is None else controller(vessel.params, f"{name}.lowlevel")
        sched = self.scheduler
        boat: Boat
        if perfect_state:
            boat = Boat(name, vessel, PerfectEstimator(vessel), ctrl)
        else:
            imu_dev = Imu(vessel, imu, np.random.default_rng(seeds[2]))
            est = Estimator(estimator, imu_dev, initial=eta, t0=self.t, name=f"{name}.estimator")
            gps_dev = Gps(vessel, est, gps, np.random.default_rng(seeds[0]))
            compass_dev = Compass(vessel, est, compass, np.random.default_rng(seeds[1]))
            boat = Boat(name, vessel, est, ctrl, gps_dev, compass_dev, imu_dev)
            sched.add_layer(
                gps_dev.name, gps_dev.config.rate_hz, gps_dev, columns=Gps.columns, sampling=True
            )
            sched.add_layer(
                compass_dev.name,
                compass_dev.config.rate_hz,
                compass_dev,
                columns=Compass.columns,
                sampling=True,
            )
            sched.add_batch_layer(
                imu_dev.name,
                imu_dev.config.rate_hz,
                imu_dev.batch,
                columns=Imu.columns,
                series=imu_dev.series,
            )
        if self.truth_rate_hz > 0.0 and math.isfinite(self.truth_rate_hz):
            sched.add_layer(
                f"{name}.truth",
                self.truth_rate_hz,
                boat.truth_layer,
                columns=TRUTH_COLUMNS,
                sampling=True,
            )
        sched.add_layer(
            f"{name}.estimator",
            self.estimator_rate_hz,
            boat.estimator_layer,
            columns=boat.estimator.columns,
            priority=Priority.ESTIMATOR,
        )
        if ctrl is not None:
            sched.add_layer(
                f"{name}.lowlevel",
                self.control_rate_hz,
                boat.lowlevel_layer,
                columns=ctrl.columns,
                priority=Priority.CONTROL,
            )
        self.boats[name] = boat
        return boat

    def add_layer(
        self,
        name: str,
        rate_hz: float,
        fn: LayerFn,
        *,
        columns: Sequence[str] = ("t",),
        priority: int = Priority.DEFAULT,
        sampling: bool = False,
        phase: float = 0.0,
        record: bool = True,
    ) -> None:
        """Register an external layer (see :meth:`Scheduler.add_layer`)."""
        self.scheduler.add_layer(
            name,
            rate_hz,
            fn,
            columns=columns,
            priority=priority,
            sampling=sampling,
            phase=phase,
            record=record,
        )

    def add_coupling(self, coupling: Coupling) -> Coupling:
        """Add an interaction between hulls, integrated jointly with them."""
        return self.world.add_coupling(coupling)

    def run(self, duration: float) -> None:
        """Advance by ``duration`` [s]."""
        self.scheduler.run(duration)

    def run_until(self, t_end: float) -> None:
        """Advance until ``t_end`` [s]."""
        self.scheduler.run_until(t_end)

    def series(self, name: str) -> TimeSeries:
        """Recorded time series of layer ``name`` (e.g. ``"port.truth"``)."""
        return self.scheduler.series(name)
