"""Vessel simulator: hull dynamics, actuators, environment, sensors, estimation, scheduling.

One role per module:

* :mod:`~hqp_caging.interfaces.hull`: QBoat-I coefficients derived from the hull figures;
* :mod:`~hqp_caging.sim.actuators`: thrusters (lag, saturation, weaker reverse) and rudder;
* :mod:`~hqp_caging.sim.vessel`: Fossen 3-DOF model of one hull, dense output;
* :mod:`~hqp_caging.sim.environment`: current and wind;
* :mod:`~hqp_caging.sim.integrators`: fixed-step integrators by name;
* :mod:`~hqp_caging.sim.world`: hulls + couplings + environment, stepped together;
* :mod:`~hqp_caging.sim.sensors`: GPS, compass, IMU;
* :mod:`~hqp_caging.sim.estimator`: position/velocity/heading estimate, staleness;
* :mod:`~hqp_caging.sim.scheduler`: multi-rate layers and their time series;
* :mod:`~hqp_caging.sim.simulation`: boats wired to the scheduler.

Conventions: world ENU (x east, y north) [m], yaw CCW from east [rad]; body x
forward, y to port, r > 0 turns to port; Fossen names eta, nu, tau.
"""

from hqp_caging.interfaces.actuation import STOP, ActuatorCommand
from hqp_caging.interfaces.estimate import StateEstimate
from hqp_caging.interfaces.hull import HullFigures, VesselParams, derive_params, qboat_params
from hqp_caging.sim.actuators import motor_command_for_thrust, thrust_from_motor
from hqp_caging.sim.environment import (
    ConstantCurrent,
    ConstantWind,
    Environment,
    GustyWind,
    VaryingCurrent,
    wind_velocity_from,
)
from hqp_caging.sim.estimator import Estimator, EstimatorConfig, PerfectEstimator
from hqp_caging.sim.integrators import INTEGRATORS, Integrator, get_integrator
from hqp_caging.sim.scheduler import Priority, Scheduler, TimeSeries
from hqp_caging.sim.sensors import Compass, CompassConfig, Gps, GpsConfig, Imu, ImuConfig
from hqp_caging.sim.simulation import Boat, Simulation
from hqp_caging.sim.vessel import ExternalForce, Vessel, point_force_to_body
from hqp_caging.sim.world import DEFAULT_DT, Coupling, ElasticTether, World

__all__ = [
    "DEFAULT_DT",
    "INTEGRATORS",
    "STOP",
    "ActuatorCommand",
    "Boat",
    "Compass",
    "CompassConfig",
    "ConstantCurrent",
    "ConstantWind",
    "Coupling",
    "ElasticTether",
    "Environment",
    "Estimator",
    "EstimatorConfig",
    "ExternalForce",
    "Gps",
    "GpsConfig",
    "GustyWind",
    "HullFigures",
    "Imu",
    "ImuConfig",
    "Integrator",
    "PerfectEstimator",
    "Priority",
    "Scheduler",
    "Simulation",
    "StateEstimate",
    "TimeSeries",
    "VaryingCurrent",
    "Vessel",
    "VesselParams",
    "World",
    "derive_params",
    "get_integrator",
    "motor_command_for_thrust",
    "point_force_to_body",
    "qboat_params",
    "thrust_from_motor",
    "wind_velocity_from",
]

# rope, floating object and active target (issue 5)
from hqp_caging.sim.floating_object import (
    ActiveTarget,
    ActiveTargetConfig,
    HullShape,
    ObjectConfig,
    ObjectCoupling,
    TargetFix,
)
from hqp_caging.sim.rope import RopeConfig, RopeCoupling, RopeLoads, RopeModel, rope_layout

__all__ += [
    "ActiveTarget",
    "ActiveTargetConfig",
    "HullShape",
    "ObjectConfig",
    "ObjectCoupling",
    "RopeConfig",
    "RopeCoupling",
    "RopeLoads",
    "RopeModel",
    "TargetFix",
    "rope_layout",
]
