"""hqp-caging: two under-actuated boats cage a floating object with a rope.

Layers, in the order data flows through one control tick (each depends only on
the ones before it):

* :mod:`hqp_caging.interfaces`: state estimate, actuator command, peer message,
  phase, frames and the hull's parameters (no dependencies);
* :mod:`hqp_caging.control`: tasks (one per module), the NSB and HQP mergers,
  the HQP backends and the low-level heading/surge loop;
* :mod:`hqp_caging.guidance`: paths the formation can fly (Dubins paths to a
  straight final leg, clear of obstacles) and the line-of-sight references
  that follow them (depends on :mod:`hqp_caging.interfaces` only);
* :mod:`hqp_caging.mission`: supervisor, agent (one vessel's tick), peer and
  target trackers;
* :mod:`hqp_caging.sim`: plant, sensors, estimator, environment, rope, object,
  radio link; depends on :mod:`hqp_caging.interfaces` only and runs the
  controller it is handed;
* :mod:`hqp_caging.app`: scenario schema, builders, mission runner, results,
  reports, CLI, bench and campaigns.

The names below load their layer on first use, so ``import hqp_caging`` loads
no QP solver, numba, scipy, pydantic or matplotlib.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from hqp_caging._lazy import lazy_getattr
from hqp_caging.errors import ConfigError, HqpCagingError, SolverError, StateError

if TYPE_CHECKING:
    from hqp_caging.control.hqp import HQPMerger, available_backends
    from hqp_caging.control.merger import Merger, MergeResult, VelocityLimits
    from hqp_caging.control.nsb import NSBMerger
    from hqp_caging.control.tasks import (
        BarycenterTask,
        CollisionTask,
        CrossTask,
        DistanceTask,
        ObstacleTask,
        OrientationTask,
    )

__version__ = "0.1.0"

_LAZY = {
    "HQPMerger": "hqp_caging.control.hqp",
    "available_backends": "hqp_caging.control.hqp",
    "Merger": "hqp_caging.control.merger",
    "MergeResult": "hqp_caging.control.merger",
    "VelocityLimits": "hqp_caging.control.merger",
    "NSBMerger": "hqp_caging.control.nsb",
    "BarycenterTask": "hqp_caging.control.tasks",
    "CollisionTask": "hqp_caging.control.tasks",
    "CrossTask": "hqp_caging.control.tasks",
    "DistanceTask": "hqp_caging.control.tasks",
    "ObstacleTask": "hqp_caging.control.tasks",
    "OrientationTask": "hqp_caging.control.tasks",
}

__all__ = [
    "BarycenterTask",
    "CollisionTask",
    "ConfigError",
    "CrossTask",
    "DistanceTask",
    "HQPMerger",
    "HqpCagingError",
    "MergeResult",
    "Merger",
    "NSBMerger",
    "ObstacleTask",
    "OrientationTask",
    "SolverError",
    "StateError",
    "VelocityLimits",
    "__version__",
    "available_backends",
]


__getattr__ = lazy_getattr(__name__, _LAZY)
