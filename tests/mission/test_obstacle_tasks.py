"""The supervisor's obstacle tasks: only nearby obstacles get one, and that changes no merge."""

from __future__ import annotations

import math
import tomllib
from types import SimpleNamespace

import numpy as np
import pytest

from hqp_caging.app.builders import build_supervisor
from hqp_caging.app.scenario import parse_scenario
from hqp_caging.control.hqp import HQPMerger
from hqp_caging.control.merger import VelocityLimits
from hqp_caging.control.nsb import NSBMerger
from hqp_caging.control.tasks import (
    BarycenterTask,
    CollisionTask,
    DistanceTask,
    ObstacleTask,
    OrientationTask,
    Task,
)
from hqp_caging.mission.supervisor.plans import OBSTACLE_TASK_REACH_M, obstacle_tasks
from hqp_caging.mission.supervisor.setup import SupervisorSetup
from tests.scenario_text import scenario_toml

#: A field of small buoys all round the lake, clear of the starts, target and goal.
FIELD = [
    (x, y)
    for x in range(-60, 110, 25)
    for y in range(-40, 140, 25)
    if min(math.dist((x, y), p) for p in ((-5, 0), (5, 0), (8, 40), (40, 75))) > 12
]


def _setup() -> SupervisorSetup:
    data = tomllib.loads(scenario_toml())
    data["obstacles"] = [{"x": float(x), "y": float(y), "radius_m": 0.5} for x, y in FIELD]
    data["guidance"] = {"mode": "point"}
    return build_supervisor(parse_scenario(data), "port").setup


def test_only_obstacles_within_reach_get_a_task() -> None:
    s = _setup()
    p = np.array([0.0, 20.0, 10.0, 20.0])
    tasks = obstacle_tasks(s, SimpleNamespace(p=p))  # type: ignore[arg-type]
    margin = s.guidance.config.clearance_margin_m
    reach = 2.0 * s.v_max / ObstacleTask.DEFAULT_GAIN + OBSTACLE_TASK_REACH_M
    names = {t.name for t in tasks}
    for i, o in enumerate(s.guidance.obstacles):
        near = min(math.hypot(p[0] - o.x, p[1] - o.y), math.hypot(p[2] - o.x, p[3] - o.y))
        assert (f"obstacle {i}" in names) == (near - o.radius - margin <= reach)
    assert 0 < len(tasks) < len(s.guidance.obstacles) / 4


@pytest.mark.parametrize("merger", [NSBMerger(), HQPMerger()], ids=["nsb", "hqp"])
def test_leaving_far_obstacles_out_changes_no_merge(merger: NSBMerger | HQPMerger) -> None:
    """The same velocities with every obstacle's task as with the nearby ones only."""
    s = _setup()
    rng = np.random.default_rng(7)
    limits = VelocityLimits(v_max=s.v_max)
    all_tasks = [
        ObstacleTask(
            (o.x, o.y),
            radius=o.radius,
            margin=s.guidance.config.clearance_margin_m,
            name=f"obstacle {i}",
        )
        for i, o in enumerate(s.guidance.obstacles)
    ]
    merged = 0
    for _ in range(60):
        c = rng.uniform((-40.0, -20.0), (80.0, 110.0))
        a = rng.uniform(-math.pi, math.pi)
        r = rng.uniform(9.0, 14.0)
        d = 0.5 * r * np.array([math.cos(a), math.sin(a)])
        p = np.array([*(c - d), *(c + d)])
        head: list[Task] = [CollisionTask(bound=8.0), DistanceTask(bound=14.0)]
        tail: list[Task] = [
            OrientationTask(desired=a + math.pi / 2 + rng.uniform(-0.5, 0.5)),
            BarycenterTask(desired=tuple(c + rng.uniform(-20.0, 20.0, 2))),
        ]
        near = obstacle_tasks(s, SimpleNamespace(p=p))  # type: ignore[arg-type]
        full = merger.merge([*head, *all_tasks, *tail], p, limits)
        some = merger.merge([*head, *near, *tail], p, limits)
        assert np.allclose(full.v, some.v, atol=1e-9), (p, full.v, some.v)
        merged += 1
    assert merged == 60


def test_the_boundary_task_joins_near_the_shore_only() -> None:
    """A scenario boundary gives the stack its task when a vessel is within reach of it."""
    data = tomllib.loads(scenario_toml())
    data["boundary"] = {"vertices": [[-45.0, -20.0], [95.0, -20.0], [95.0, 125.0], [-45.0, 125.0]]}
    data["guidance"] = {"mode": "point"}
    s = build_supervisor(parse_scenario(data), "port").setup
    task = s.guidance.boundary_task
    assert task is not None and task is s.guidance.boundary_task  # built once
    margin = s.guidance.config.clearance_margin_m
    reach = 2.0 * s.v_max / ObstacleTask.DEFAULT_GAIN + OBSTACLE_TASK_REACH_M
    for x in (0.0, 95.0 - margin - reach - 5.0, 95.0 - margin - reach + 0.5, 90.0, 97.0):
        p = np.array([x - 10.0, 50.0, x, 50.0])
        names = [t.name for t in obstacle_tasks(s, SimpleNamespace(p=p))]  # type: ignore[arg-type]
        assert ("boundary" in names) == (95.0 - x - margin <= reach), x
