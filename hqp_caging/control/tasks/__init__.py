"""Task functions of the caging mission, one per module (paper section IV)."""

from hqp_caging.control.tasks.barycenter import BarycenterTask
from hqp_caging.control.tasks.boundary import BoundaryTask
from hqp_caging.control.tasks.collision import CollisionTask
from hqp_caging.control.tasks.cross import CrossTask
from hqp_caging.control.tasks.distance import DistanceTask
from hqp_caging.control.tasks.obstacle import ObstacleTask
from hqp_caging.control.tasks.orientation import OrientationTask
from hqp_caging.control.tasks.task import EqualityTask, SetTask, Task, TaskEvaluation, TaskKind

__all__ = [
    "BarycenterTask",
    "BoundaryTask",
    "CollisionTask",
    "CrossTask",
    "DistanceTask",
    "EqualityTask",
    "ObstacleTask",
    "OrientationTask",
    "SetTask",
    "Task",
    "TaskEvaluation",
    "TaskKind",
]
