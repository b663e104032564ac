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
* otherwise a shortest-path search over *via-poses*: poses on two rings
  around each (inflated) obstacle, tangent to the ring in both directions, and
  poses set in from the boundary's corners; edges are the shortest clear
  Dubins word between two poses. A via-pose's edges to all others are built
  and checked at once (vectorised) when the search first leaves it and kept
  for every later plan among the same obstacles; Dijkstra from the start is
  kept per start pose and grown only as far as a search needs.

The clearance test is the sampled one (samples every ``check_step_m`` keep
clearance + step / 2), decided from the exact gap of the path's lines and
arcs wherever that settles it. When nothing is clear,
:class:`~hqp_caging.errors.GuidanceError` says why. :func:`plan_best` tries
approach headings around the preferred one and keeps the cheapest plan
(length plus a cost per radian of deviation); with obstacles, when no heading
is clear, it asks less clearance of the start's first edge (a way out).
"""

from __future__ import annotations

import functools
import heapq
import math
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hqp_caging._types import FloatArray
from hqp_caging.errors import (
    GuidanceError,
    SearchBudgetError,
    require_nonnegative,
    require_positive,
)
from hqp_caging.guidance.config import GuidanceConfig
from hqp_caging.guidance.dubins import DubinsPath, batch_segments, dubins_batch, dubins_paths
from hqp_caging.guidance.obstacles import (
    Boundary,
    Circle,
    circle_gaps,
    clearance_of_points,
    path_gap,
    segment_gaps,
)
from hqp_caging.guidance.path import Path, Pose, Segment, line
from hqp_caging.interfaces.geometry import wrap_angle

__all__ = [
    "PlannedPath",
    "heading_candidates",
    "plan",
    "plan_best",
    "plan_with",
    "search_budget_scope",
]

#: Margin [m] by which the exact gap must clear a threshold to decide without sampling.
_DECIDE_TOL_M = 1e-9
#: Search graphs kept (:data:`_GRAPHS`); the cache is emptied when full.
_GRAPH_CACHE_SIZE = 64
#: Word statuses kept per obstacle set and radius (:data:`_STATIC`); emptied when full.
_STATIC_PAIRS = 400_000
#: Start rows and target columns kept per graph; emptied when full.
_END_CACHE_SIZE = 512
#: Search-budget units of one batch of edge checks, whatever its size (its set-up).
_CALL_UNITS = 100


class _OutOfBudgetError(Exception):
    """The active planning request spent its budget (:func:`_charge`)."""


@dataclass
class _Budget:
    """Search-budget units left to one planning request, of ``total``."""

    total: float
    left: float


class _Requests(threading.local):
    """The planning request under way in this thread (at most one: the outermost scope counts)."""

    def __init__(self) -> None:
        self.active: list[_Budget] = []


_REQUESTS = _Requests()


@contextmanager
def search_budget_scope(units: float) -> Iterator[None]:
    """One planning request: the planning calls inside share ``units`` of search budget.

    Scopes nest: an enclosing scope's budget covers the calls of an inner one
    (``plan_best`` inside a request made of several plans, say). Each thread
    has its own scope (a request on a worker thread has its own budget).
    """
    active = _REQUESTS.active
    if active:
        yield
        return
    active.append(_Budget(units, units))
    try:
        yield
    finally:
        active.pop()


def _charge(units: float) -> None:
    """Spend ``units`` of the active request's budget; :class:`_OutOfBudgetError` if short."""
    active = _REQUESTS.active
    if active:
        b = active[0]
        if b.left < units:
            b.left = 0.0
            raise _OutOfBudgetError
        b.left -= units


def _spent(where: tuple[tuple[float, float, float], tuple[float, float]]) -> SearchBudgetError:
    active = _REQUESTS.active
    total = active[0].total if active else math.nan
    return SearchBudgetError(*where, f"search budget of {total:.0f} checks spent")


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


class _Checker:
    """Clearance test of paths and points against circles and a boundary.

    A path is clear when every sample of it (every ``step`` [m], segment ends
    included) keeps ``clearance + step / 2`` [m]: then, the distance being
    1-Lipschitz along the path, every point keeps ``clearance``. The test
    decides from the exact (closed-form) smallest gap g of the path's lines
    and arcs where it can: g >= clearance + step / 2 means every sample does
    too; g < clearance means the sample nearest the closest point (at most
    step / 2 away) has less than clearance + step / 2. Only a path with g in
    between is sampled, so the answers are those of the sampled test.
    """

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
        self.circles = np.array([(o.x, o.y, o.radius) for o in self.obstacles]).reshape(-1, 3)
        self.accept = clearance + 0.5 * step + _DECIDE_TOL_M
        self.reject = clearance - _DECIDE_TOL_M
        #: (obstacles and boundary, the other circles): the same test in two
        #: parts, the first's answers kept across plans (:meth:`word_status`)
        self.split: tuple[_Checker, _Checker] | None = None

    @property
    def empty(self) -> bool:
        """True with nothing to keep clear of."""
        return not self.obstacles and self.boundary is None

    @property
    def cost(self) -> int:
        """Search-budget units of one pose pair's words: one per circle and boundary edge, + 1."""
        edges = 0 if self.boundary is None else len(self.boundary.vertices)
        return len(self.obstacles) + edges + 1

    def key(self) -> tuple[object, ...]:
        """What the answers depend on."""
        return (self.obstacles, self.boundary, self.clearance, self.step)

    def gap(self, points: FloatArray) -> tuple[float, str]:
        """Smallest gap [m] of ``points`` and what is nearest there."""
        rep = clearance_of_points(points, self.obstacles, self.boundary)
        return rep.gap, rep.blocker

    def _min_gap(self, points: FloatArray) -> float:
        gap = math.inf
        if len(self.circles):
            gap = float(np.min(circle_gaps(points, self.circles)))
        if self.boundary is not None:
            gap = min(gap, float(np.min(self.boundary.gap(points))))
        return gap

    def clear_path(self, path: Path) -> bool:
        """True when every point of ``path`` keeps the clearance (the sampled test's answer)."""
        if self.empty:
            return True
        exact = path_gap(path, self.obstacles, self.boundary, self.accept)
        if exact >= self.accept:
            return True
        if exact < self.reject:
            return False
        return self._min_gap(path.sample(self.step)) >= self.clearance + 0.5 * self.step

    def sampled_clear(self, pieces: FloatArray) -> FloatArray:
        """The sampled test on words given as pieces (m, 3, 5): True where clear.

        Each piece is sampled as :meth:`Path.sample` does (every at most
        ``step``, both ends included); a word is clear when every sample keeps
        clearance + step / 2 [m].
        """
        m = len(pieces)
        flat = pieces.reshape(-1, 5)
        counts = np.maximum(1, np.ceil(flat[:, 4] / self.step).astype(np.int64)) + 1
        owner = np.repeat(np.arange(len(flat)), counts)
        offsets = np.cumsum(counts) - counts
        j = np.arange(len(owner)) - offsets[owner]
        seg = flat[owner]
        s = seg[:, 4] * j / (counts[owner] - 1)
        x0, y0, h0, k = seg[:, 0], seg[:, 1], seg[:, 2], seg[:, 3]
        straight = np.abs(k) < 1e-12
        ks = np.where(straight, 1.0, k)
        h = h0 + k * s
        x = np.where(straight, x0 + s * np.cos(h0), x0 + (np.sin(h) - np.sin(h0)) / ks)
        y = np.where(straight, y0 + s * np.sin(h0), y0 - (np.cos(h) - np.cos(h0)) / ks)
        pts = np.column_stack((x, y))
        gap = np.full(len(pts), math.inf)
        if len(self.circles):
            gap = np.minimum(gap, np.min(circle_gaps(pts, self.circles), axis=1))
        if self.boundary is not None:
            gap = np.minimum(gap, self.boundary.gap(pts))
        word_of = owner // 3
        worst = np.full(m, math.inf)
        np.minimum.at(worst, word_of, gap)
        return np.asarray(worst >= self.clearance + 0.5 * self.step)

    def clear_points(self, points: FloatArray, extra: float = 0.0) -> FloatArray:
        """Mask (n,): the points (n, 2) [m] at least clearance + ``extra`` [m] from everything."""
        gap = np.full(len(points), math.inf)
        if len(points) and len(self.circles):
            gap = np.min(circle_gaps(points, self.circles), axis=1)
        if len(points) and self.boundary is not None:
            gap = np.minimum(gap, self.boundary.gap(points))
        return np.asarray(gap >= self.clearance + extra)

    def clear_point(self, p: tuple[float, float], extra: float = 0.0) -> bool:
        """True when ``p`` [m] is at least clearance + ``extra`` [m] from everything."""
        return self._min_gap(np.array([p])) >= self.clearance + extra

    def word_status(self, rows: FloatArray, lengths: FloatArray) -> FloatArray:
        """Status (m, 8) of :func:`dubins_batch` words: 1 clear, 0 blocked, -1 undecided.

        ``rows`` (m, 8, 3, 5) are the words' pieces (:func:`batch_segments`),
        ``lengths`` (m, 8, 3) their lengths (NaN: no such word, blocked). The
        words start at poses inside the boundary (the search's nodes).
        """
        m = rows.shape[0]
        gaps = segment_gaps(rows.reshape(-1, 5), self.circles, self.boundary, self.accept)
        gaps = gaps.reshape(m, 8, 3)
        g = np.min(gaps, axis=2)
        status = np.where(g >= self.accept, 1.0, np.where(g < self.reject, 0.0, -1.0))
        return np.asarray(np.where(np.isnan(lengths[:, :, 0]), 0.0, status))

    def pair_status(
        self, src: FloatArray, dst: FloatArray, radius: float, rows: FloatArray, lengths: FloatArray
    ) -> FloatArray:
        """:meth:`word_status` of the words from ``src`` to ``dst`` (m, 3) at ``radius`` [m].

        With :attr:`split`, the part against the obstacles and the boundary is
        kept per pose pair (:data:`_STATIC`), so a plan among the same
        obstacles with another keep-clear circle (the object, moved) only
        checks that circle: clear when both parts are clear, blocked when
        either is, else undecided (the gap of the whole is the smaller one).
        """
        if self.split is None:
            return self.word_status(rows, lengths)
        static, extra = self.split
        key = (*static.key(), radius)
        known = _STATIC.get(key)
        if known is None:
            if len(_STATIC) >= _GRAPH_CACHE_SIZE:
                _STATIC.clear()
            known = _STATIC[key] = {}
        pairs = list(zip(map(tuple, src.tolist()), map(tuple, dst.tolist()), strict=True))
        missing = [i for i, k in enumerate(pairs) if k not in known]
        if missing:
            found = static.word_status(rows[missing], lengths[missing])
            if len(known) >= _STATIC_PAIRS:
                known.clear()
            for i, st in zip(missing, found, strict=True):
                known[pairs[i]] = st
        first = np.stack([known[k] for k in pairs])
        second = extra.word_status(rows, lengths)
        both = np.where((first == 1.0) & (second == 1.0), 1.0, -1.0)
        return np.asarray(np.where((first == 0.0) | (second == 0.0), 0.0, both))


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


@functools.lru_cache(maxsize=256)
def _vias(
    obstacles: tuple[Circle, ...],
    boundary: Boundary | None,
    radius: float,
    clearance: float,
    angles: int,
) -> tuple[Pose, ...]:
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
    return tuple(vias)


def _clear_word(
    words: Sequence[DubinsPath], checker: _Checker
) -> tuple[DubinsPath, Path] | tuple[None, None]:
    for w in words:
        p = w.path()
        if checker.clear_path(p):
            return w, p
    return None, None


def _edge_costs(src: FloatArray, dst: FloatArray, radius: float, checker: _Checker) -> FloatArray:
    """Length [m] of the shortest clear Dubins word from each ``src`` to each ``dst`` pose (m, 3).

    inf where no word is clear. Decided on all words at once from the exact
    gaps; a pair whose shortest not-blocked word is undecided is settled by
    :func:`_clear_word` (the sampled test).
    """
    m = len(src)
    out = np.full(m, math.inf)
    if m == 0:
        return out
    _charge(m * checker.cost + _CALL_UNITS)
    lengths, kappa = dubins_batch(src, dst, radius)
    total = np.sum(lengths, axis=2)  # NaN for missing words
    status = (
        np.where(np.isnan(total), 0.0, 1.0)
        if checker.empty
        else checker.pair_status(src, dst, radius, batch_segments(src, lengths, kappa), lengths)
    )
    order = np.argsort(np.where(np.isnan(total), np.inf, total), axis=1, kind="stable")
    st_sorted = np.take_along_axis(status, order, axis=1)
    len_sorted = np.take_along_axis(total, order, axis=1)
    idx = np.arange(m)
    while True:
        live = st_sorted != 0.0
        has = np.any(live, axis=1)
        first = np.argmax(live, axis=1)
        first_status = st_sorted[idx, first]
        undecided = np.flatnonzero(has & (first_status == -1.0))
        if len(undecided) == 0:
            break
        # settle the undecided words by the sampled test, all at once
        words = order[undecided, first[undecided]]
        rows = batch_segments(src[undecided], lengths[undecided], kappa)
        pieces = rows[np.arange(len(undecided)), words]
        ok = checker.sampled_clear(pieces)
        st_sorted[undecided, first[undecided]] = np.where(ok, 1.0, 0.0)
    clear = has & (first_status == 1.0)
    out[clear] = len_sorted[idx, first][clear]
    return out


#: Direct costs already found: (start, end, radius, checker's set-up) -> cost [m].
_DIRECT: dict[tuple[object, ...], float] = {}


def _direct_cost(a: Pose, b: Pose, radius: float, checker: _Checker) -> float:
    """:func:`_edge_costs` of the one pair ``a`` -> ``b``, remembered."""
    key = (a, b, radius, *checker.key())
    known = _DIRECT.get(key)
    if known is None:
        if len(_DIRECT) >= _STATIC_PAIRS:
            _DIRECT.clear()
        known = float(
            _edge_costs(np.array([a.as_tuple()]), np.array([b.as_tuple()]), radius, checker)[0]
        )
        _DIRECT[key] = known
    return known


class _Graph:
    """The via-poses of one search set-up and the edge costs found between them.

    The via-to-via costs do not depend on the start or the goal, so the plans
    of one mission (every approach heading tried, every re-plan) share them;
    rows are computed when the search first expands a via-pose.
    """

    def __init__(self, vias: Sequence[Pose], radius: float, checker: _Checker) -> None:
        self.vias = tuple(vias)
        self.poses = np.array([v.as_tuple() for v in self.vias], dtype=np.float64).reshape(-1, 3)
        self.radius = radius
        self.checker = checker
        self.rows: dict[int, FloatArray] = {}
        self.starts: dict[tuple[Pose, float], FloatArray] = {}
        self.dropped: set[tuple[int, Pose]] = set()
        self.lasts: dict[Pose, FloatArray] = {}
        self.trees: dict[tuple[Pose, float], _Tree] = {}

    def row(self, i: int) -> FloatArray:
        """Costs [m] from via ``i`` to every via (inf to itself)."""
        known = self.rows.get(i)
        if known is None:
            src = np.repeat(self.poses[i : i + 1], len(self.poses), axis=0)
            known = _edge_costs(src, self.poses, self.radius, self.checker)
            known[i] = math.inf
            self.rows[i] = known
        return known

    def from_pose(self, pose: Pose, checker: _Checker) -> FloatArray:
        """Costs [m] from ``pose`` to every via, the edges checked by ``checker``."""
        key = (pose, checker.clearance)
        known = self.starts.get(key)
        if known is None:
            if len(self.starts) >= _END_CACHE_SIZE:
                self.starts.clear()
            src = np.repeat(np.array([pose.as_tuple()]), len(self.poses), axis=0)
            known = _edge_costs(src, self.poses, self.radius, checker)
            self.starts[key] = known
        return known

    def last_edges(self, target: Pose, vias: npt.NDArray[np.intp]) -> FloatArray:
        """Costs [m] from the via-poses ``vias`` to ``target`` (kept per target)."""
        known = self.lasts.get(target)
        if known is None:
            if len(self.lasts) >= _END_CACHE_SIZE:
                self.lasts.clear()
            known = self.lasts[target] = np.full(len(self.vias), np.nan)
        todo = vias[np.isnan(known[vias])]
        if len(todo):
            dst = np.repeat(np.array([target.as_tuple()]), len(todo), axis=0)
            known[todo] = _edge_costs(self.poses[todo], dst, self.radius, self.checker)
        return np.asarray(known[vias])

    def tree(self, pose: Pose, checker: _Checker) -> _Tree:
        """The shortest-path tree from ``pose`` (grown as far as the searches needed so far)."""
        key = (pose, checker.clearance)
        known = self.trees.get(key)
        if known is None:
            if len(self.trees) >= _END_CACHE_SIZE:
                self.trees.clear()
            known = _Tree(self, self.from_pose(pose, checker))
            self.trees[key] = known
        return known


class _Tree:
    """Dijkstra from one start over a graph's via-poses, grown on demand.

    ``g`` holds the shortest distance [m] of every settled via-pose (and a
    tentative one of the others), ``parent`` its predecessor (-1: the start).
    Each search settles only as many via-poses as it needs; the next search
    from the same start goes on from there.
    """

    def __init__(self, graph: _Graph, from_start: FloatArray) -> None:
        self.graph = graph
        n = len(from_start)
        self.g = from_start.copy()
        self.parent = np.full(n, -1, dtype=np.int32)
        self.closed = np.zeros(n, dtype=bool)
        self.heap = [(float(self.g[j]), int(j)) for j in np.flatnonzero(np.isfinite(self.g))]
        heapq.heapify(self.heap)

    def frontier(self) -> float:
        """Smallest tentative distance [m] of a via-pose not yet settled (inf: none left)."""
        heap = self.heap
        while heap and (self.closed[heap[0][1]] or heap[0][0] > self.g[heap[0][1]]):
            heapq.heappop(heap)
        return heap[0][0] if heap else math.inf

    def settle(self, count: int) -> None:
        """Settle up to ``count`` more via-poses, nearest first."""
        for _ in range(count):
            if not math.isfinite(self.frontier()):
                return
            row = self.graph.row(self.heap[0][1])  # first: a spent budget leaves all as it was
            gu, u = heapq.heappop(self.heap)
            self.closed[u] = True
            cand = gu + row
            better = np.flatnonzero((cand < self.g) & ~self.closed)
            self.g[better] = cand[better]
            self.parent[better] = u
            for j in better:
                heapq.heappush(self.heap, (float(cand[j]), int(j)))


#: Via-poses settled between two looks at the last edges (:func:`_route`).
_SETTLE_BATCH = 8


#: Word statuses against obstacles and boundary: (obstacles, boundary, clearance,
#: step, radius) -> {(start pose, end pose) as float triples: status (8,)}.
_STATIC: dict[tuple[object, ...], dict[tuple[object, object], FloatArray]] = {}
#: Search graphs by set-up: (obstacles, boundary, clearance, step, radius, vias).
_GRAPHS: dict[tuple[object, ...], _Graph] = {}


def _graph(vias: Sequence[Pose], radius: float, checker: _Checker) -> _Graph:
    key = (*checker.key(), radius, tuple(vias))
    g = _GRAPHS.get(key)
    if g is None:
        if len(_GRAPHS) >= _GRAPH_CACHE_SIZE:
            _GRAPHS.clear()
        g = _Graph(vias, radius, checker)
        _GRAPHS[key] = g
    return g


def _search(
    start: Pose,
    target: Pose,
    vias: Sequence[Pose],
    radius: float,
    checker: _Checker,
    start_checker: _Checker | None = None,
    limit: float = math.inf,
) -> tuple[list[Segment], tuple[Pose, ...]] | None:
    """Shortest route from ``start`` to ``target`` through ``vias``; None if not connected.

    Nodes: the start, the target and the via-poses clear of everything by the
    clearance plus a check step. Edges: the shortest clear Dubins word, its
    exact length the cost. Dijkstra from the start over the via-poses (kept
    for the next target from the same start), then the cheapest last edge to
    the target. Each edge of the route is rebuilt and checked one by one.
    ``start_checker`` (default ``checker``) checks the edges out of the start;
    routes of ``limit`` [m] or more are not looked for.
    """
    first_checker = checker if start_checker is None else start_checker
    kept = checker.clear_points(np.array([v.point for v in vias]).reshape(-1, 2), checker.step)
    graph = _graph([v for v, ok in zip(vias, kept, strict=True) if ok], radius, checker)
    for _ in range(_RESEARCH_LIMIT):
        found = _route(start, target, graph, first_checker, limit)
        if found is None:
            return None
        route = [start, *(graph.vias[i] for i in found), target]
        segs: list[Segment] = []
        failed = -1
        for k in range(len(route) - 1):
            ck = first_checker if k == 0 else checker
            _, p = _clear_word(dubins_paths(route[k], route[k + 1], radius), ck)
            if p is None:
                failed = k
                break
            segs.extend(s for s in p.segments if s.length > 0.0)
        if failed < 0:
            return segs, tuple(graph.vias[i] for i in found)
        # the batch and the single test disagreed at rounding level: drop the edge
        a = -1 if failed == 0 else found[failed - 1]
        b = -1 if failed == len(found) else found[failed]
        if a < 0 and b < 0:
            return None
        if a < 0:
            graph.from_pose(start, first_checker)[b] = math.inf
        elif b < 0:
            graph.dropped.add((a, target))
        else:
            graph.row(a)[b] = math.inf
        graph.trees.clear()
    return None


#: Via-poses whose last edge to the target is costed at a time (nearest bound first).
_LAST_EDGE_CHUNK = 16
#: Searches repeated at most this often after dropping an edge the single test refused.
_RESEARCH_LIMIT = 8


def _route(
    start: Pose, target: Pose, graph: _Graph, start_checker: _Checker, limit: float = math.inf
) -> list[int] | None:
    """Indices of the via-poses on the shortest route start -> target; None if none.

    Dijkstra from ``start`` over the via-poses (:class:`_Tree`, kept per start:
    every heading and leg tried from one pose shares it), grown only while an
    unsettled via-pose could still end a shorter route (its distance is at
    least the frontier's, its last edge at least its chord to the target).
    The last edges to the target are costed from the settled via-poses,
    nearest bound first, in chunks; the start's own direct word counts too.
    Routes of ``limit`` [m] or more are not looked for (None).
    """
    tree = graph.tree(start, start_checker)
    direct = _direct_cost(start, target, graph.radius, start_checker)
    chord = np.hypot(graph.poses[:, 0] - target.x, graph.poses[:, 1] - target.y)
    n = len(chord)
    allowed = np.ones(n, dtype=bool)
    for a, t in graph.dropped:
        if t == target:
            allowed[a] = False
    total = np.full(n, math.inf)
    seen = np.zeros(n, dtype=bool)
    best_total = min(direct, limit)
    while True:
        bound = tree.g + chord
        fresh = np.flatnonzero(tree.closed & ~seen & allowed & (bound < best_total))
        seen |= tree.closed  # a settled via-pose's bound only falls behind best_total
        for k in range(0, len(fresh), _LAST_EDGE_CHUNK):  # nearest bounds first
            order = fresh[np.argsort(bound[fresh], kind="stable")]
            chunk = order[k : k + _LAST_EDGE_CHUNK]
            chunk = chunk[bound[chunk] < best_total]
            if len(chunk) == 0:
                break
            total[chunk] = tree.g[chunk] + graph.last_edges(target, chunk)
            best_total = min(best_total, float(np.min(total[chunk])))
        frontier = tree.frontier()
        if not math.isfinite(frontier):
            break
        open_chord = chord[~tree.closed]
        if frontier + float(np.min(open_chord)) >= best_total:
            break
        tree.settle(_SETTLE_BATCH)
    best = int(np.argmin(total)) if n else -1
    if best < 0 or not float(total[best]) < limit or direct <= float(total[best]):
        return [] if direct < limit else None
    route: list[int] = []
    k = best
    while k >= 0:
        route.insert(0, k)
        k = int(tree.parent[k])
    return route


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
    start_clearance_m: float | None = None,
    search_limit_m: float = math.inf,
    search_budget: float = math.inf,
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
        start_clearance_m: clearance [m] asked of the start and of the path's
            first edge (to the first via-pose, or the whole way to the final
            leg without one), at most ``clearance_m`` (default: it): a
            formation that drifted into the clearance, or is headed for an
            obstacle too close to turn past at the full clearance, gets a way
            out instead of no path. Everything after the first edge keeps the
            full clearance.
        search_limit_m: when the direct words are blocked, search only for
            paths shorter than this [m] (final leg included); 0: no search.
        search_budget: the most work this call may do, in checks of one pose
            pair's Dubins words against one circle or boundary edge (inside
            :func:`plan_best`, its budget covers every call).

    Raises:
        SearchBudgetError: the budget was spent before a path was found.
        GuidanceError: the start or the final leg is within the clearance, or
            no clear path was found.
        ConfigError: a non-positive length, radius, clearance or step.
    """
    where = start.as_tuple(), (float(goal[0]), float(goal[1]))
    with search_budget_scope(search_budget):
        try:
            return _plan(
                start,
                goal,
                approach_heading,
                final_leg_m,
                turning_radius_m,
                obstacles,
                boundary,
                clearance_m,
                keep_clear_before_leg,
                check_step_m,
                via_angles,
                start_clearance_m,
                search_limit_m,
            )
        except _OutOfBudgetError:
            raise _spent(where) from None


def _plan(
    start: Pose,
    goal: tuple[float, float],
    approach_heading: float,
    final_leg_m: float,
    turning_radius_m: float,
    obstacles: Sequence[Circle],
    boundary: Boundary | None,
    clearance_m: float,
    keep_clear_before_leg: Sequence[Circle],
    check_step_m: float,
    via_angles: int,
    start_clearance_m: float | None,
    search_limit_m: float,
) -> PlannedPath:
    """:func:`plan`'s work, inside its budget scope."""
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
    start_c = clearance
    if start_clearance_m is not None:
        start_c = min(clearance, require_nonnegative("plan.start_clearance_m", start_clearance_m))
    full = _Checker(obstacles, boundary, clearance, step)
    gap, who = full.gap(np.array([start.point]))
    if gap < start_c:
        raise GuidanceError(*where, f"start within {gap:.2f} m of {who} (need {start_c:.2f} m)")
    leg_path = Path([leg])
    gap, who = (math.inf, "") if full.clear_path(leg_path) else full.gap(leg_path.sample(step))
    if gap < clearance + 0.5 * step:
        raise GuidanceError(
            *where, f"final leg within {gap:.2f} m of {who} (need {clearance:.2f} m)"
        )
    before = _Checker((*obstacles, *keep_clear_before_leg), boundary, clearance, step)
    if keep_clear_before_leg and not full.empty:
        before.split = (full, _Checker(keep_clear_before_leg, None, clearance, step))
    p = None
    if math.isfinite(_direct_cost(start, leg_start, radius, before)):
        _, p = _clear_word(dubins_paths(start, leg_start, radius), before)
    if p is not None:
        segs = [s for s in p.segments if s.length > 0.0]
        return PlannedPath(Path([*segs, leg]), heading)
    relaxed = None
    if start_c < clearance:
        # the keep-clear circles keep their full clearance (radius grown by the relief)
        grown = (Circle(k.x, k.y, k.radius + clearance - start_c) for k in keep_clear_before_leg)
        relaxed = _Checker((*obstacles, *grown), boundary, start_c, step)
    if search_limit_m <= final_leg_m:
        raise GuidanceError(*where, f"no direct path shorter than {search_limit_m:.2f} m")
    vias = _vias((*obstacles, *keep_clear_before_leg), boundary, radius, clearance, via_angles)
    found = _search(start, leg_start, vias, radius, before, relaxed, search_limit_m - final_leg_m)
    if found is None:
        short = "" if math.isinf(search_limit_m) else f" shorter than {search_limit_m:.2f} m"
        raise GuidanceError(
            *where,
            f"no clear path{short} through {len(vias)} via-poses at clearance {clearance:.2f} m",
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
    start_clearance_m: float | None = None,
    search_limit_m: float = math.inf,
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
        start_clearance_m=start_clearance_m,
        search_limit_m=search_limit_m,
        search_budget=config.search_budget,
    )


#: Fractions of the clearance asked of the start and the first edge when no
#: heading gives a path at the full clearance (:func:`plan_best`), in order.
START_RELIEF = (0.75, 0.5, 0.25, 0.0)


def _plan_heading(
    config: GuidanceConfig,
    start: Pose,
    goal: tuple[float, float],
    obstacles: Sequence[Circle],
    boundary: Boundary | None,
    final_leg_m: float | None,
    keep_clear_before_leg: Sequence[Circle],
    start_clearance_m: float | None,
    heading: float,
    search_limit_m: float,
) -> PlannedPath:
    """:func:`plan_with` on ``heading`` [rad], searching paths up to ``search_limit_m`` [m]."""
    return plan_with(
        config,
        start,
        goal,
        heading,
        obstacles,
        boundary,
        final_leg_m=final_leg_m,
        keep_clear_before_leg=keep_clear_before_leg,
        start_clearance_m=start_clearance_m,
        search_limit_m=search_limit_m,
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

    With obstacles or a boundary, when no heading gives a path at the full
    clearance, the start and the path's first edge are asked for less
    (:data:`START_RELIEF` of the clearance, in turn; the keep-clear circles
    keep theirs): a formation that drifted into the clearance, or is headed
    for an obstacle too close to turn past, gets the way out that stays
    farthest from it. The rest of the path keeps the full clearance.

    The whole call shares ``config.search_budget``: when it is spent, the
    cheapest plan found so far is returned, or :class:`SearchBudgetError`
    raised if there is none.

    Raises:
        SearchBudgetError: the budget was spent before any heading gave a path.
        GuidanceError: no heading gives a clear path, even with the relief
            (the first failure's reason).
    """
    with search_budget_scope(config.search_budget):
        return _plan_best(
            config,
            start,
            goal,
            preferred_heading,
            obstacles,
            boundary,
            final_leg_m,
            keep_clear_before_leg,
            cost_m_per_rad,
            max_deviation_rad,
        )


def _plan_best(
    config: GuidanceConfig,
    start: Pose,
    goal: tuple[float, float],
    preferred_heading: float,
    obstacles: Sequence[Circle],
    boundary: Boundary | None,
    final_leg_m: float | None,
    keep_clear_before_leg: Sequence[Circle],
    cost_m_per_rad: float | None,
    max_deviation_rad: float | None,
) -> PlannedPath:
    """:func:`plan_best`'s work, inside its budget scope."""
    first: GuidanceError | None = None
    spent: SearchBudgetError | None = None
    chord = math.dist(start.point, goal)
    w = config.heading_cost_m_per_rad if cost_m_per_rad is None else cost_m_per_rad
    spread = config.heading_max_deviation_rad if max_deviation_rad is None else max_deviation_rad
    levels: list[float | None] = [None]
    if obstacles or boundary is not None:
        levels += [f * config.clearance_m for f in START_RELIEF]
    cands = heading_candidates(preferred_heading, config.heading_step_rad, spread)
    devs = [abs(wrap_angle(h - preferred_heading)) for h in cands]
    for start_clearance in levels:
        # the same choice as trying the headings in turn with full searches (the
        # least cost, the earliest on a tie), found cheaper: first every
        # heading's direct words, then searches only for paths that could still
        # beat the best cost so far (a path is no shorter than the chord)
        found: list[PlannedPath | None] = [None] * len(cands)
        errors: list[GuidanceError | None] = [None] * len(cands)
        final = [False] * len(cands)  # the start or the final leg is blocked
        plan_at = functools.partial(
            _plan_heading,
            config,
            start,
            goal,
            obstacles,
            boundary,
            final_leg_m,
            keep_clear_before_leg,
            start_clearance,
        )
        for i, heading in enumerate(cands):
            try:
                found[i] = plan_at(heading, 0.0)
            except SearchBudgetError as exc:
                spent = exc
                break
            except GuidanceError as exc:
                errors[i] = exc
                final[i] = not exc.reason.startswith("no direct path")
        costs = [
            math.inf if f is None else f.path.length + w * d
            for f, d in zip(found, devs, strict=True)
        ]
        for i, heading in enumerate(cands):
            best = min(costs)
            if spent or found[i] is not None or final[i] or chord + w * devs[i] >= best:
                continue
            try:
                planned = plan_at(heading, best - w * devs[i])
                found[i] = planned
                costs[i] = planned.path.length + w * devs[i]
                errors[i] = None
            except SearchBudgetError as exc:
                spent = exc
            except GuidanceError as exc:
                errors[i] = exc
        best = min(costs)
        if math.isfinite(best):
            chosen = found[costs.index(best)]
            assert chosen is not None
            return chosen
        if spent is not None:
            raise spent
        first = first or next(e for e in errors if e is not None)
    assert first is not None
    raise GuidanceError(
        first.start, first.goal, f"{first.reason}; and for every other approach heading tried"
    )
