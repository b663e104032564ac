"""Plan a path the formation can fly: bounded curvature, forward only, a straight final leg.

:func:`plan` builds, from the formation's pose to a goal point, a path made of

1. a Dubins path (arcs of the turning radius R and straight lines) from the
   start pose to the start of the final leg, then
2. the straight *final leg* of the requested length, ending at the goal on the
   requested approach heading.

Its curvature never exceeds 1/R and it never reverses. Every point of it keeps
``clearance_m`` from the circular obstacles and from the boundary polygon (the
clearance is half the formation's width plus a margin, so the boats and the
rope stay clear too). The search, in order:

* the six Dubins words from the start to the final leg, shortest first; the
  first clear one is the path;
* otherwise a lazy A* search over *via-poses*: poses on two rings around each
  (inflated) obstacle, tangent to the ring in both directions, and poses set in
  from the boundary's corners; edges are the shortest clear Dubins word between
  two poses; edge lengths are computed when a pose is expanded and an edge is
  checked for clearance only when the search reaches it.

When nothing is clear, :class:`~hqp_caging.errors.GuidanceError` says why.
:func:`plan_best` tries approach headings around the preferred one and keeps
the cheapest plan (length plus a cost per radian of deviation).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.errors import GuidanceError, require_nonnegative, require_positive
from hqp_caging.guidance.config import GuidanceConfig
from hqp_caging.guidance.dubins import DubinsPath, dubins_paths
from hqp_caging.guidance.obstacles import Boundary, Circle, circle_gaps, clearance_of_points
from hqp_caging.guidance.path import Path, Pose, Segment, line
from hqp_caging.interfaces.geometry import wrap_angle

__all__ = ["PlannedPath", "heading_candidates", "plan", "plan_best", "plan_with"]

#: Spacing of the first, coarse clearance pass over a candidate path [m].
_COARSE_STEP_M = 2.0


@dataclass(frozen=True)
class PlannedPath:
    """A planned path and how it was found.

    Attributes:
        path: the path; its last segment is the final leg.
        approach_heading: heading of the final leg [rad].
        vias: the via-poses the path passes through (empty for a direct path).
    """

    path: Path
    approach_heading: float
    vias: tuple[Pose, ...] = ()

    @property
    def final_leg(self) -> Segment:
        """The straight final leg (the path's last segment)."""
        return self.path.segments[-1]


#: Remembered clearance answers: (obstacles, boundary, clearance, step, segments) -> clear.
_CLEAR_MEMO: dict[tuple[object, ...], bool] = {}
#: At most this many answers are kept (the memo is emptied when full).
_CLEAR_MEMO_SIZE = 200_000


class _Checker:
    """Clearance test of sampled points against circles and a boundary."""

    def __init__(
        self,
        obstacles: Sequence[Circle],
        boundary: Boundary | None,
        clearance: float,
        step: float,
    ) -> None:
        self.obstacles = tuple(obstacles)
        self.boundary = boundary
        self.clearance = clearance
        self.step = step
        self._circles = np.array([(o.x, o.y, o.radius) for o in self.obstacles]).reshape(-1, 3)

    def gap(self, points: FloatArray) -> tuple[float, str]:
        """Smallest gap [m] of ``points`` and what is nearest there."""
        rep = clearance_of_points(points, self.obstacles, self.boundary)
        return rep.gap, rep.blocker

    def _min_gap(self, points: FloatArray) -> float:
        gap = math.inf
        if len(self._circles):
            gap = float(np.min(circle_gaps(points, self._circles)))
        if self.boundary is not None:
            gap = min(gap, float(np.min(self.boundary.gap(points))))
        return gap

    def clear_path(self, path: Path) -> bool:
        """True when every point of ``path`` keeps the clearance.

        Answers are remembered (:data:`_CLEAR_MEMO`): the planners of one
        mission ask about the same candidate paths again and again (every
        heading tried re-checks the edges between the start and the via-poses).
        """
        if not self.obstacles and self.boundary is None:
            return True
        key = (self.obstacles, self.boundary, self.clearance, self.step, path.segments)
        known = _CLEAR_MEMO.get(key)
        if known is None:
            known = self._clear_path(path)
            if len(_CLEAR_MEMO) >= _CLEAR_MEMO_SIZE:
                _CLEAR_MEMO.clear()
            _CLEAR_MEMO[key] = known
        return known

    def _clear_path(self, path: Path) -> bool:
        # a coarse pass first: a sample inside the clearance rejects the path at once
        if self._min_gap(path.sample(_COARSE_STEP_M)) < self.clearance:
            return False
        # samples every `step`: asking for clearance + step/2 at them guarantees
        # clearance in between (the distance is 1-Lipschitz along the path)
        return self._min_gap(path.sample(self.step)) >= self.clearance + 0.5 * self.step

    def clear_point(self, p: tuple[float, float], extra: float = 0.0) -> bool:
        """True when ``p`` [m] is at least clearance + ``extra`` [m] from everything."""
        return self._min_gap(np.array([p])) >= self.clearance + extra


def heading_candidates(preferred: float, step: float, max_deviation: float) -> list[float]:
    """``preferred`` and the headings around it, nearest first [rad].

    ``preferred, preferred + step, preferred - step, preferred + 2 step, ...``
    up to ``max_deviation`` [rad] either side, wrapped to (-pi, pi], without
    repeating a heading (at max_deviation = pi the opposite heading once).
    """
    require_positive("heading_candidates.step", step)
    require_nonnegative("heading_candidates.max_deviation", max_deviation)
    out = [wrap_angle(preferred)]
    k = 1
    while k * step <= max_deviation + 1e-12:
        for sgn in (1.0, -1.0):
            h = wrap_angle(preferred + sgn * k * step)
            if all(abs(wrap_angle(h - o)) > 1e-9 for o in out):
                out.append(h)
        k += 1
    return out


def _vias(
    obstacles: Sequence[Circle],
    boundary: Boundary | None,
    radius: float,
    clearance: float,
    angles: int,
) -> list[Pose]:
    vias: list[Pose] = []
    for c in obstacles:
        rho = c.radius + clearance
        for ring in (rho + 0.5 * radius, rho + 1.5 * radius):
            for k in range(angles):
                a = 2.0 * math.pi * k / angles
                x, y = c.x + ring * math.cos(a), c.y + ring * math.sin(a)
                vias.append(Pose(x, y, wrap_angle(a + 0.5 * math.pi)))  # counter-clockwise
                vias.append(Pose(x, y, wrap_angle(a - 0.5 * math.pi)))  # clockwise
    if boundary is not None:
        v = boundary.vertices
        n = len(v)
        ccw = boundary.signed_area > 0.0
        for k in range(n):
            prev, cur, nxt = v[k - 1], v[k], v[(k + 1) % n]
            e_in = math.atan2(cur[1] - prev[1], cur[0] - prev[0])
            e_out = math.atan2(nxt[1] - cur[1], nxt[0] - cur[0])
            # inward normals of both edges; the bisector points into the polygon
            sgn = 1.0 if ccw else -1.0
            n1 = (-sgn * math.sin(e_in), sgn * math.cos(e_in))
            n2 = (-sgn * math.sin(e_out), sgn * math.cos(e_out))
            bx, by = n1[0] + n2[0], n1[1] + n2[1]
            norm = math.hypot(bx, by)
            if norm < 1e-9:
                continue
            inset = clearance + radius
            x, y = cur[0] + inset * bx / norm, cur[1] + inset * by / norm
            for h in (e_in, e_out, e_in + math.pi, e_out + math.pi):
                vias.append(Pose(x, y, wrap_angle(h)))
    return vias


def _clear_word(
    words: Sequence[DubinsPath], checker: _Checker
) -> tuple[DubinsPath, Path] | tuple[None, None]:
    for w in words:
        p = w.path()
        if checker.clear_path(p):
            return w, p
    return None, None


def _search(
    start: Pose,
    target: Pose,
    vias: Sequence[Pose],
    radius: float,
    checker: _Checker,
) -> tuple[list[Segment], tuple[Pose, ...]] | None:
    """Lazy A* from ``start`` to ``target`` through ``vias``; None if not connected."""
    nodes = [start, target, *(v for v in vias if checker.clear_point(v.point, checker.step))]
    n = len(nodes)

    def h(i: int) -> float:
        return math.hypot(nodes[i].x - target.x, nodes[i].y - target.y)

    words: dict[tuple[int, int], list[DubinsPath]] = {}
    closed: dict[int, tuple[int, Path | None]] = {}
    # entries: (f, g, node, parent, checked path or None)
    heap: list[tuple[float, float, int, int, Path | None]] = [(h(0), 0.0, 0, -1, None)]
    counter_g: dict[int, float] = {}
    while heap:
        _, g, v, u, edge = heapq.heappop(heap)
        if v in closed:
            continue
        if u >= 0 and edge is None:  # lazy: check the edge's words now
            cands = words[(u, v)]
            w, p = _clear_word(cands, checker)
            if w is None or p is None:
                continue
            g_u = counter_g[u]
            if w.length > cands[0].length + 1e-9:  # longer than assumed: requeue
                g_new = g_u + w.length
                heapq.heappush(heap, (g_new + h(v), g_new, v, u, p))
                continue
            edge = p
        closed[v] = (u, edge)
        counter_g[v] = g
        if v == 1:
            segs: list[Segment] = []
            passed: list[Pose] = []
            k = v
            while k != 0:
                parent, e = closed[k]
                assert e is not None
                segs[:0] = [s for s in e.segments if s.length > 0.0]
                if parent != 0:
                    passed.insert(0, nodes[parent])
                k = parent
            return segs, tuple(passed)
        for w_ in range(n):
            if w_ in closed or w_ == 0:
                continue
            cands = dubins_paths(nodes[v], nodes[w_], radius)
            words[(v, w_)] = cands
            g_w = g + cands[0].length
            heapq.heappush(heap, (g_w + h(w_), g_w, w_, v, None))
    return None


def plan(
    start: Pose,
    goal: tuple[float, float],
    approach_heading: float,
    final_leg_m: float,
    turning_radius_m: float,
    obstacles: Sequence[Circle] = (),
    boundary: Boundary | None = None,
    clearance_m: float = 0.0,
    *,
    keep_clear_before_leg: Sequence[Circle] = (),
    check_step_m: float = 0.25,
    via_angles: int = 12,
) -> PlannedPath:
    """Shortest flyable path from ``start`` to ``goal`` ending on a straight final leg.

    Args:
        start: the formation's pose: barycenter [m] and orientation sigma_o [rad].
        goal: the point the path ends at [m].
        approach_heading: heading of the final leg [rad].
        final_leg_m: length of the final leg [m], > 0.
        turning_radius_m: turning radius R [m] (curvature <= 1/R everywhere).
        obstacles: circles to keep ``clearance_m`` from (their rim).
        boundary: polygon to stay inside, ``clearance_m`` from its edges.
        clearance_m: required clearance [m] (half the formation's width plus a margin).
        keep_clear_before_leg: circles to keep clear of before the final leg
            only (e.g. the object on the way to its approach leg).
        check_step_m: spacing of the clearance checks [m].
        via_angles: via-poses per ring around an obstacle.

    Raises:
        GuidanceError: the start or the final leg is within the clearance, or
            no clear path was found.
        ConfigError: a non-positive length, radius, clearance or step.
    """
    final_leg_m = require_positive("plan.final_leg_m", final_leg_m)
    radius = require_positive("plan.turning_radius_m", turning_radius_m)
    clearance = require_nonnegative("plan.clearance_m", clearance_m)
    step = require_positive("plan.check_step_m", check_step_m)
    gx, gy = float(goal[0]), float(goal[1])
    heading = wrap_angle(approach_heading)
    leg_start = Pose(
        gx - final_leg_m * math.cos(heading), gy - final_leg_m * math.sin(heading), heading
    )
    leg = line(leg_start, final_leg_m)
    obstacles = tuple(obstacles)
    where = start.as_tuple(), (gx, gy)
    full = _Checker(obstacles, boundary, clearance, step)
    gap, who = full.gap(np.array([start.point]))
    if gap < clearance:
        raise GuidanceError(*where, f"start within {gap:.2f} m of {who} (need {clearance:.2f} m)")
    gap, who = full.gap(Path([leg]).sample(step))
    if gap < clearance + 0.5 * step:
        raise GuidanceError(
            *where, f"final leg within {gap:.2f} m of {who} (need {clearance:.2f} m)"
        )
    before = _Checker((*obstacles, *keep_clear_before_leg), boundary, clearance, step)
    _, p = _clear_word(dubins_paths(start, leg_start, radius), before)
    if p is not None:
        segs = [s for s in p.segments if s.length > 0.0]
        return PlannedPath(Path([*segs, leg]), heading)
    vias = _vias((*obstacles, *keep_clear_before_leg), boundary, radius, clearance, via_angles)
    found = _search(start, leg_start, vias, radius, before)
    if found is None:
        raise GuidanceError(
            *where, f"no clear path through {len(vias)} via-poses at clearance {clearance:.2f} m"
        )
    segs, passed = found
    return PlannedPath(Path([*segs, leg]), heading, passed)


def plan_with(
    config: GuidanceConfig,
    start: Pose,
    goal: tuple[float, float],
    approach_heading: float,
    obstacles: Sequence[Circle] = (),
    boundary: Boundary | None = None,
    *,
    final_leg_m: float | None = None,
    keep_clear_before_leg: Sequence[Circle] = (),
) -> PlannedPath:
    """:func:`plan` with the radius, clearance and checks of ``config``.

    ``final_leg_m`` defaults to ``config.final_leg_m``.
    """
    return plan(
        start,
        goal,
        approach_heading,
        config.final_leg_m if final_leg_m is None else final_leg_m,
        config.turning_radius_m,
        obstacles,
        boundary,
        config.clearance_m,
        keep_clear_before_leg=keep_clear_before_leg,
        check_step_m=config.check_step_m,
        via_angles=config.via_angles,
    )


def plan_best(
    config: GuidanceConfig,
    start: Pose,
    goal: tuple[float, float],
    preferred_heading: float,
    obstacles: Sequence[Circle] = (),
    boundary: Boundary | None = None,
    *,
    final_leg_m: float | None = None,
    keep_clear_before_leg: Sequence[Circle] = (),
    cost_m_per_rad: float | None = None,
    max_deviation_rad: float | None = None,
) -> PlannedPath:
    """The cheapest clear plan over approach headings around ``preferred_heading``.

    Tries :func:`heading_candidates` (``config.heading_step_rad`` apart, up to
    ``config.heading_max_deviation_rad`` either side) and keeps the plan of
    least cost = length [m] + ``config.heading_cost_m_per_rad`` x |deviation
    from the preferred heading| [rad]: the preferred heading where it costs
    little, a nearby one where the preferred one is blocked or would need a
    loop. Candidates whose deviation alone, plus the straight distance to the
    goal, already costs more than the best plan are not planned.
    ``cost_m_per_rad`` and ``max_deviation_rad`` override the configuration's.

    Raises:
        GuidanceError: no heading gives a clear path (the preferred heading's reason).
    """
    first: GuidanceError | None = None
    best: tuple[float, PlannedPath] | None = None
    chord = math.dist(start.point, goal)
    w = config.heading_cost_m_per_rad if cost_m_per_rad is None else cost_m_per_rad
    spread = config.heading_max_deviation_rad if max_deviation_rad is None else max_deviation_rad
    for heading in heading_candidates(preferred_heading, config.heading_step_rad, spread):
        dev = abs(wrap_angle(heading - preferred_heading))
        if best is not None and chord + w * dev >= best[0]:
            break  # candidates come nearest first: no later one can be cheaper
        try:
            planned = plan_with(
                config,
                start,
                goal,
                heading,
                obstacles,
                boundary,
                final_leg_m=final_leg_m,
                keep_clear_before_leg=keep_clear_before_leg,
            )
        except GuidanceError as exc:
            first = first or exc
            continue
        cost = planned.path.length + w * dev
        if best is None or cost < best[0]:
            best = (cost, planned)
    if best is not None:
        return best[1]
    assert first is not None
    raise GuidanceError(
        first.start, first.goal, f"{first.reason}; and for every other approach heading tried"
    )
