"""hqp-caging: two under-actuated boats cage a floating object with a rope.

Layers (paper Figure 2): :mod:`hqp_caging.tasks` (task functions),
:mod:`hqp_caging.nsb` and :mod:`hqp_caging.hqp` (task mergers),
and, in later modules, the supervisor, the low-level controller and the
simulator.
"""

from hqp_caging.errors import ConfigError, HqpCagingError, SolverError, StateError
from hqp_caging.hqp import HQPMerger, available_backends
from hqp_caging.merger import MergeResult, VelocityLimits
from hqp_caging.nsb import NSBMerger
from hqp_caging.tasks import (
    BarycenterTask,
    CollisionTask,
    CrossTask,
    DistanceTask,
    ObstacleTask,
    OrientationTask,
)

__version__ = "0.1.0"

__all__ = [
    "BarycenterTask",
    "CollisionTask",
    "ConfigError",
    "CrossTask",
    "DistanceTask",
    "HQPMerger",
    "HqpCagingError",
    "MergeResult",
    "NSBMerger",
    "ObstacleTask",
    "OrientationTask",
    "SolverError",
    "StateError",
    "VelocityLimits",
    "__version__",
    "available_backends",
]
