"""Line-of-sight following: convergence on lines and arcs, speed profile, progress monitor."""

from __future__ import annotations

import dataclasses
import itertools
import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hqp_caging.errors import ConfigError, StateError
from hqp_caging.guidance import los
from hqp_caging.guidance.config import GuidanceConfig
from hqp_caging.guidance.los import (
    GuidanceReference,
    LosFollower,
    ProgressMonitor,
    SpeedProfile,
    VirtualTarget,
    los_reference,
)
from hqp_caging.guidance.path import Path, Pose
from hqp_caging.interfaces.geometry import wrap_angle

PROFILE = SpeedProfile(cruise_mps=0.6, arrival_mps=0.15, slowdown_m=12.0)
DELTA = 8.0
DT = 0.1


def straight() -> Path:
    """300 m north from the origin."""
    return Path.chain(Pose(0.0, 0.0, math.pi / 2), [(0.0, 300.0)])


def circle(radius: float, turns: float = 3.0) -> Path:
    """Counter-clockwise circle of ``radius`` [m] round the origin, from (radius, 0)."""
    return Path.chain(
        Pose(radius, 0.0, math.pi / 2), [(1.0 / radius, turns * 2 * math.pi * radius)]
    )


def fly_point(
    path: Path, start: tuple[float, float], seconds: float, gain: float = 0.0
) -> list[GuidanceReference]:
    """A point moving at the reference velocity (+ gain * (point - position))."""
    follower = LosFollower(path, DELTA, PROFILE, window_m=30.0)
    x, y = start
    refs = []
    for _ in range(int(seconds / DT)):
        ref = follower.reference((x, y))
        refs.append(ref)
        vx = ref.velocity[0] + gain * (ref.point[0] - x)
        vy = ref.velocity[1] + gain * (ref.point[1] - y)
        x, y = x + vx * DT, y + vy * DT
    return refs


def fly_unicycle(
    path: Path,
    start: Pose,
    seconds: float,
    turn_rate_max: float,
    heading_gain: float = 0.5,
) -> list[GuidanceReference]:
    """An under-actuated vehicle: forward at the reference speed, rate-limited turn."""
    follower = LosFollower(path, DELTA, PROFILE, window_m=30.0)
    x, y, psi = start.x, start.y, start.heading
    refs = []
    for _ in range(int(seconds / DT)):
        ref = follower.reference((x, y))
        refs.append(ref)
        r = ref.course_rate + heading_gain * wrap_angle(ref.course - psi)
        r = max(-turn_rate_max, min(turn_rate_max, r))
        psi += r * DT
        x += ref.speed * math.cos(psi) * DT
        y += ref.speed * math.sin(psi) * DT
    return refs


@settings(max_examples=20)
@given(st.floats(min_value=-30.0, max_value=30.0).filter(lambda e: abs(e) > 1.0))
def test_point_converges_on_a_straight_line(offset: float) -> None:
    """From an off-path start the cross-track error shrinks monotonically below 5 cm."""
    refs = fly_point(straight(), (-offset, 10.0), 250.0)
    errors = [abs(r.cross_track) for r in refs]
    assert errors[0] == pytest.approx(abs(offset), abs=1e-9)
    assert all(b <= a + 1e-9 for a, b in itertools.pairwise(errors))
    assert errors[-1] < 0.05


@settings(max_examples=20)
@given(st.floats(min_value=-12.0, max_value=12.0).filter(lambda e: abs(e) > 1.0))
def test_point_converges_on_an_arc(offset: float) -> None:
    """On a circle of radius 25 m, inside or outside, the cross-track error falls below 5 cm."""
    path = circle(25.0)
    refs = fly_point(path, (25.0 - offset, 0.0), 250.0)
    assert abs(refs[0].cross_track) == pytest.approx(abs(offset), abs=1e-9)
    assert abs(refs[-1].cross_track) < 0.05
    assert refs[-1].s > refs[0].s + 100.0  # and it went round, not stopped


def test_barycenter_task_feedback_speeds_convergence() -> None:
    """Adding Lambda (sigma_d - sigma), as the barycenter task does, converges faster."""
    plain = fly_point(straight(), (15.0, 0.0), 60.0)
    fed = fly_point(straight(), (15.0, 0.0), 60.0, gain=0.1)
    assert abs(fed[-1].cross_track) < abs(plain[-1].cross_track)


@pytest.mark.parametrize(
    ("path", "start"),
    [
        (straight(), Pose(20.0, 0.0, math.pi / 2)),
        (straight(), Pose(-15.0, 5.0, 0.0)),  # heading across the path
        (circle(25.0), Pose(35.0, 0.0, math.pi / 2)),
        (circle(25.0), Pose(17.0, 0.0, 0.0)),
    ],
)
def test_unicycle_converges_from_off_path_starts(path: Path, start: Pose) -> None:
    """A forward-only, rate-limited vehicle ends within 0.2 m of the path, lines and arcs."""
    refs = fly_unicycle(path, start, 300.0, turn_rate_max=0.1)
    tail = refs[-200:]
    assert max(abs(r.cross_track) for r in tail) < 0.2


def test_on_the_path_orientation_and_course_are_the_tangent() -> None:
    """With no cross-track error sigma_o,d and chi_d are the tangent angle, their rates U kappa."""
    path = circle(25.0)
    ref = los_reference(path, (0.0, 25.0), DELTA, PROFILE)
    assert ref.cross_track == pytest.approx(0.0, abs=1e-9)
    assert ref.orientation == pytest.approx(math.pi)  # at the top, heading west
    assert ref.course == pytest.approx(math.pi)
    assert ref.orientation_rate == pytest.approx(PROFILE.cruise_mps / 25.0)
    assert ref.course_rate == pytest.approx(PROFILE.cruise_mps / 25.0)
    assert ref.velocity == pytest.approx((-PROFILE.cruise_mps, 0.0), abs=1e-12)
    assert ref.point == pytest.approx((0.0, 25.0))


def test_line_of_sight_course_aims_delta_ahead() -> None:
    """Off a straight line the course aims at the point Delta ahead of the closest one."""
    ref = los_reference(straight(), (-6.0, 50.0), DELTA, PROFILE)
    assert ref.cross_track == pytest.approx(6.0)  # west of a path heading north is left
    assert ref.aim == pytest.approx((0.0, 50.0 + DELTA))
    assert ref.course == pytest.approx(math.atan2(DELTA, 6.0))
    assert ref.orientation == pytest.approx(math.pi / 2)  # the formation faces along the path
    assert ref.orientation_rate == 0.0
    assert math.hypot(*ref.velocity) == pytest.approx(ref.speed)


def test_past_the_end_it_leads_on_forward_at_arrival_speed() -> None:
    """Past the end the reference runs on along the final tangent, never backwards."""
    path = straight()
    ref = los_reference(path, (1.0, 310.0), DELTA, PROFILE)
    assert ref.s == pytest.approx(310.0)
    assert ref.to_go == pytest.approx(-10.0)
    assert ref.point == pytest.approx((0.0, 310.0))
    assert ref.speed == PROFILE.arrival_mps
    assert ref.velocity[1] > 0.0
    before = los_reference(path, (0.0, -5.0), DELTA, PROFILE)
    assert before.s == pytest.approx(-5.0)
    assert before.velocity[1] == pytest.approx(PROFILE.cruise_mps)


def test_speed_profile_slows_along_the_final_leg() -> None:
    """Cruise until slowdown_m to go, then linear down to the arrival speed, held past the end."""
    p = PROFILE
    assert p.speed(100.0) == p.cruise_mps
    assert p.speed(12.0) == p.cruise_mps
    assert p.speed(6.0) == pytest.approx(0.5 * (p.cruise_mps + p.arrival_mps))
    assert p.speed(0.0) == p.arrival_mps
    assert p.speed(-3.0) == p.arrival_mps
    speeds = [p.speed(12.0 - 0.1 * k) for k in range(121)]
    assert all(b <= a for a, b in itertools.pairwise(speeds))
    with pytest.raises(StateError):
        SpeedProfile(0.2, 0.5, 10.0)
    with pytest.raises(ConfigError):
        SpeedProfile(0.5, 0.2, 0.0)
    cfg = GuidanceConfig()
    assert SpeedProfile.from_config(cfg).slowdown_m == cfg.slowdown_m


def test_arrival_on_the_final_leg_is_slow() -> None:
    """A point flown to the end of a path arrives at the arrival speed."""
    path = Path.chain(Pose(0.0, 0.0, 0.0), [(0.0, 30.0)])
    refs = fly_point(path, (0.0, 0.0), 200.0)
    at_end = min(refs, key=lambda r: abs(r.to_go))
    assert at_end.speed == pytest.approx(PROFILE.arrival_mps, abs=0.01)


def test_follower_starts_at_the_path_start() -> None:
    """The first closest point is searched near s0 = 0, not where another stretch is nearer."""
    r = 24.0
    path = Path.chain(Pose(0.0, 0.0, math.pi / 2), [(0.0, 20.0), (1.0 / r, 2.0 * math.pi * r)])
    q = (-5.0, 0.0)  # 5 m from the start, 3.6 m from the circle's far side
    assert LosFollower(path, DELTA, PROFILE, s0=None).reference(q).s > 100.0
    ref = LosFollower(path, DELTA, PROFILE).reference(q)
    assert ref.s == pytest.approx(0.0)
    assert ref.cross_track == pytest.approx(5.0)


def test_follower_keeps_to_its_stretch_of_a_hairpin() -> None:
    """Where the path comes back past itself the follower does not jump to the return leg."""
    path = Path.chain(
        Pose(0.0, 0.0, math.pi / 2), [(0.0, 30.0), (0.25, 4.0 * math.pi), (0.0, 30.0)]
    )
    follower = LosFollower(path, DELTA, PROFILE)
    follower.reference((0.0, 5.0))
    ref = follower.reference((-5.0, 8.0))  # nearer the return leg than the first leg
    assert ref.s == pytest.approx(8.0)
    assert ref.cross_track == pytest.approx(5.0)
    assert LosFollower.from_config(path, GuidanceConfig()).window_m == 30.0


def _ref(s: float, e: float) -> GuidanceReference:
    return GuidanceReference(
        s=s,
        point=(0.0, s),
        velocity=(0.0, 0.5),
        orientation=math.pi / 2,
        orientation_rate=0.0,
        course=math.pi / 2,
        course_rate=0.0,
        speed=0.5,
        path_heading=math.pi / 2,
        curvature=0.0,
        cross_track=e,
        to_go=100.0 - s,
        aim=(0.0, s + DELTA),
    )


def test_progress_monitor_detects_stall_and_off_path() -> None:
    """No progress over a full window is a stall; a large cross-track error is off the path."""
    mon = ProgressMonitor(window_s=30.0, min_progress_m=2.0, max_cross_track_m=8.0)
    for t in range(0, 31):
        status = mon.update(float(t), _ref(10.0 + 0.5 * t, 1.0))
    assert status.window_full
    assert status.progress == pytest.approx(15.0)
    assert not status.stalled
    assert not status.replan
    for t in range(31, 70):
        status = mon.update(float(t), _ref(25.0 + 0.01 * (t - 31), 1.0))
    assert status.stalled
    assert status.replan
    off = mon.update(70.0, _ref(25.5, -9.0))
    assert off.off_path
    assert off.replan
    done = mon.update(71.0, _ref(101.0, 0.0))
    assert done.finished
    mon.reset()
    fresh = mon.update(72.0, _ref(0.0, 0.0))
    assert not fresh.window_full
    assert not fresh.stalled
    with pytest.raises(StateError):
        mon.update(10.0, _ref(0.0, 0.0))


def test_finished_path_is_not_a_stall() -> None:
    """Past the end, no progress does not ask for a new path (the supervisor decides)."""
    mon = ProgressMonitor(window_s=5.0, min_progress_m=2.0, max_cross_track_m=8.0)
    for t in range(10):
        status = mon.update(float(t), _ref(100.5, 0.0))
    assert status.stalled
    assert status.finished
    assert not status.replan


def _random_path(rng: np.random.Generator) -> Path:
    """1-6 pieces: lines, arcs (some over a full turn), zero-length pieces."""
    pieces: list[tuple[float, float]] = []
    for _ in range(int(rng.integers(1, 7))):
        kind = rng.choice(["S", "L", "R", "0"])
        radius = float(rng.uniform(1.5, 30.0))
        length = float(rng.uniform(0.5, 2.5 * math.pi * radius if kind != "S" else 40.0))
        kappa = {"S": 0.0, "0": 0.0, "L": 1.0 / radius, "R": -1.0 / radius}[str(kind)]
        pieces.append((kappa, 0.0 if kind == "0" else length))
    x, y, heading = rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-4, 4)
    start = Pose(float(x), float(y), float(heading))
    return Path.chain(start, pieces)


def test_compiled_reference_is_the_python_reference_bit_for_bit() -> None:
    """Random line-and-arc paths, points near and far, windows inside, across and past the
    path (also one-sided and the whole path): every field of the compiled reference has
    the Python path's bits."""
    assert los.prepare_compiled_reference()  # numba is a dependency; the project's Python 3.11
    kernel = los._load_kernel()
    rng = np.random.default_rng(11)
    checked = 0
    for _ in range(300):
        path = _random_path(rng)
        profile = SpeedProfile(
            float(rng.uniform(0.5, 1.2)),
            0.3,
            float(rng.uniform(5.0, 30.0)),
            float(rng.choice([1.2, math.inf])),
            float(rng.uniform(0.0, 8.0)),
        )
        for _ in range(20):
            s0 = float(rng.uniform(-5.0, path.length + 5.0))
            base = path.point(min(max(s0, 0.0), path.length))
            spread = float(rng.choice([0.0, 0.5, 5.0, 40.0]))
            q = (base[0] + float(rng.normal(0, spread)), base[1] + float(rng.normal(0, spread)))
            lo, hi = sorted(float(v) for v in rng.uniform(-10.0, path.length + 10.0, 2))
            lo, hi = [(lo, hi), (-math.inf, math.inf), (lo, math.inf), (-math.inf, hi)][
                int(rng.integers(4))
            ]
            if max(lo, 0.0) > min(hi, path.length):
                continue
            delta = float(rng.uniform(1.0, 10.0))
            got = los._compiled_reference(kernel, path, q[0], q[1], delta, profile, lo, hi)
            want = los._python_reference(path, q, delta, profile, lo, hi)
            assert _bits(got) == _bits(want)
            checked += 1
    assert checked > 4000


def _bits(ref: GuidanceReference) -> list[bytes]:
    values: list[float] = []
    for v in dataclasses.astuple(ref):
        values += v if isinstance(v, tuple) else [v]
    return [struct.pack("<d", v) for v in values]


def test_los_reference_takes_the_python_path_for_what_the_kernel_is_not_given() -> None:
    """An empty window, a non-finite point and a non-float point behave as before."""
    path = Path.chain(Pose(0.0, 0.0, 0.0), [(0.0, 10.0), (0.1, 5.0)])
    profile = SpeedProfile(1.0, 0.3, 5.0)
    with pytest.raises(StateError):
        los_reference(path, (1.0, 1.0), 3.0, profile, 20.0, 30.0)
    with pytest.raises(StateError):
        los_reference(path, (math.nan, 1.0), 3.0, profile)
    a = los_reference(path, (np.float64(4.0), 1), 3.0, profile)
    b = los._python_reference(path, (4.0, 1.0), 3.0, profile, -math.inf, math.inf)
    assert _bits(a) == _bits(b)


def test_compiled_hypot_is_cpythons_hypot() -> None:
    """Scales from subnormal to 1e300, zeros, infinities and NaNs."""
    from hqp_caging.guidance._los_kernel import py_hypot

    rng = np.random.default_rng(5)
    for scale in (1e-315, 1e-305, 1e-3, 1.0, 40.0, 1e200):
        for x, y in (rng.normal(size=(3000, 2)) * scale).tolist():
            assert struct.pack("<d", py_hypot(x, y)) == struct.pack("<d", math.hypot(x, y))
    special = [0.0, -0.0, math.inf, -math.inf, 5e-324, -2.0]
    for x in special:
        for y in special:
            assert struct.pack("<d", py_hypot(x, y)) == struct.pack("<d", math.hypot(x, y))
    assert math.isnan(py_hypot(math.nan, 1.0)) and py_hypot(math.nan, math.inf) == math.inf


def test_compiled_virtual_target_is_the_python_update_bit_for_bit() -> None:
    """Random paths, targets before, on and past the path, closest points behind and ahead
    (the lead clamp both ways), irregular time steps: the same arc lengths and points."""
    assert los.prepare_compiled_reference()
    kernel = los._virtual
    assert kernel is not None
    rng = np.random.default_rng(12)
    for _ in range(300):
        path = _random_path(rng)
        profile = SpeedProfile(0.8, 0.3, float(rng.uniform(5.0, 30.0)), 1.2, 5.0)
        lead = float(rng.choice([0.0, 3.0, 8.0]))
        a, b = VirtualTarget(path, profile, lead), VirtualTarget(path, profile, lead)
        t, closest = 0.0, float(rng.uniform(-5.0, path.length))
        assert a.update(t, closest) == b._python_update(t, closest)  # the first call
        for _ in range(15):
            t += float(rng.choice([0.0, 0.5, 1.0, 7.0]))
            closest += float(rng.normal(0.5, 3.0))
            got = a._compiled_update(kernel, t, closest)
            want = b._python_update(t, closest)
            assert struct.pack("<3d", *got, a.s) == struct.pack("<3d", *want, b.s)
    with pytest.raises(StateError):
        a.update(t - 1.0, closest)
