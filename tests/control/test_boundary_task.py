"""The boundary task: signed distances, inward rows, bad input, what it makes the mergers do."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hqp_caging.control.hqp import HQPMerger
from hqp_caging.control.merger import VelocityLimits
from hqp_caging.control.nsb import NSBMerger
from hqp_caging.control.tasks import BarycenterTask, BoundaryTask, CollisionTask, DistanceTask
from hqp_caging.errors import ConfigError

SQUARE = [(0.0, 0.0), (40.0, 0.0), (40.0, 40.0), (0.0, 40.0)]
#: A concave shore: a square with a notch cut down from its top edge to (20, 25).
NOTCHED = [(0.0, 0.0), (40.0, 0.0), (40.0, 40.0), (20.0, 25.0), (0.0, 40.0)]


def brute_signed_distance(verts: list[tuple[float, float]], x: float, y: float) -> float:
    """Distance to the nearest of 2000 points per edge, signed by a winding-number test."""
    best = math.inf
    winding = 0.0
    n = len(verts)
    for i in range(n):
        (ax, ay), (bx, by) = verts[i], verts[(i + 1) % n]
        for t in np.linspace(0.0, 1.0, 2001):
            best = min(best, math.hypot(x - (ax + t * (bx - ax)), y - (ay + t * (by - ay))))
        turn = math.atan2(by - y, bx - x) - math.atan2(ay - y, ax - x)
        winding += math.remainder(turn, 2 * math.pi)
    inside = abs(winding) > math.pi
    return best if inside else -best


@pytest.mark.parametrize("verts", [SQUARE, SQUARE[::-1], NOTCHED, NOTCHED[::-1]])
def test_signed_distance_matches_a_brute_force_one(verts: list[tuple[float, float]]) -> None:
    task = BoundaryTask(verts)
    rng = np.random.default_rng(3)
    for _ in range(40):
        q = tuple(float(v) for v in rng.uniform(-10.0, 50.0, 4))
        got = task.value(q)  # type: ignore[arg-type]
        for k in (0, 1):
            want = brute_signed_distance(verts, q[2 * k], q[2 * k + 1])
            assert got[k] == pytest.approx(want, abs=0.02), (q, k)


@pytest.mark.parametrize("verts", [SQUARE, NOTCHED[::-1]])
def test_rows_are_the_gradient_and_point_inward(verts: list[tuple[float, float]]) -> None:
    task = BoundaryTask(verts)
    rng = np.random.default_rng(5)
    h = 1e-6
    checked = 0
    for _ in range(400):
        p = rng.uniform(-10.0, 50.0, 4)
        jac = task.compute_jacobian(p)
        fd = np.stack(
            [
                (task.compute_value(p + h * e) - task.compute_value(p - h * e)) / (2 * h)
                for e in np.eye(4)
            ],
            axis=1,
        )
        # away from the kinks (points with two nearest edges) the rows are the gradient
        # everywhere, kinks included, each row is one vessel's unit direction
        assert np.allclose(np.linalg.norm(jac[:, :2], axis=1), [1.0, 0.0])
        assert np.allclose(np.linalg.norm(jac[:, 2:], axis=1), [0.0, 1.0])
        if np.abs(jac - fd).max() > 1e-3:
            continue
        checked += 1
        # a small step along a row's gradient goes deeper inside (or back in) at unit rate
        for k in (0, 1):
            step = np.zeros(4)
            step[2 * k : 2 * k + 2] = 1e-5 * jac[k, 2 * k : 2 * k + 2]
            gain = task.compute_value(p + step)[k] - task.compute_value(p)[k]
            assert gain == pytest.approx(1e-5, rel=1e-3)
    assert checked > 300


def test_on_the_edge_the_row_is_the_inward_normal() -> None:
    for verts in (SQUARE, SQUARE[::-1]):
        task = BoundaryTask(verts)
        assert task.value((20.0, 0.0, 40.0, 20.0)) == (0.0, 0.0)
        assert task.rows((20.0, 0.0, 40.0, 20.0)) == ((0.0, 1.0, 0.0, 0.0), (0.0, 0.0, -1.0, 0.0))


@pytest.mark.parametrize(
    ("verts", "margin", "why"),
    [
        ([(0.0, 0.0), (1.0, 1.0)], 2.0, "at least 3"),
        ([(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)], 2.0, "no area"),
        ([(0.0, 0.0), (1.0, math.nan), (2.0, 0.0)], 2.0, "finite"),
        ([(0.0, 0.0), (0.0, 0.0), (4.0, 0.0), (0.0, 4.0)], 2.0, "repeats"),
        (SQUARE, -1.0, "margin"),
        ("shore", 2.0, "vertices"),
    ],
)
def test_bad_input_names_the_field(verts: object, margin: float, why: str) -> None:
    with pytest.raises(ConfigError, match=why) as info:
        BoundaryTask(verts, margin=margin)  # type: ignore[arg-type]
    assert info.value.field.startswith("boundary.")


@pytest.mark.parametrize("merger", [NSBMerger(), HQPMerger()], ids=["nsb", "hqp"])
def test_a_goal_past_the_shore_is_refused_by_the_task(merger: NSBMerger | HQPMerger) -> None:
    """Without the task the barycenter task drives both boats out; with it they turn back in."""
    p = np.array([38.5, 20.0, 38.5, 30.0])  # both 1.5 m from the east shore, margin 2 m
    limits = VelocityLimits(v_max=1.5)
    safety = [CollisionTask(bound=8.0), DistanceTask(bound=14.0)]
    out = BarycenterTask(desired=(60.0, 25.0))
    free = merger.merge([*safety, out], p, limits).v
    held = merger.merge([*safety, BoundaryTask(SQUARE, margin=2.0), out], p, limits).v
    assert free[0] > 0.5 and free[2] > 0.5  # eastward, out of the lake
    assert held[0] < 0.0 and held[2] < 0.0  # back inside, towards the margin
