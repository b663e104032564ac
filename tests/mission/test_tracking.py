"""The active target's tracker: a constant-velocity Kalman filter of noisy, late fixes."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from hqp_caging.errors import ConfigError
from hqp_caging.mission.tracking import TargetTracker, update_all


def test_noise_free_fixes_of_a_steady_target_are_followed_without_lag() -> None:
    """Fixes of a target at 0.5 m/s (1 Hz, stamped at their measurement time): after a few
    fixes the position asked for half a second later is where the target is by then."""
    trk = TargetTracker(noise_m=0.0)
    vx, vy = 0.3, 0.4
    for k in range(10):
        assert trk.update(2.0 + vx * k, -1.0 + vy * k, float(k))
    x, y = trk.position(9.5)
    assert x == pytest.approx(2.0 + vx * 9.5, abs=1e-3)
    assert y == pytest.approx(-1.0 + vy * 9.5, abs=1e-3)
    assert trk.velocity == pytest.approx((vx, vy), abs=1e-3)


def test_noisy_fixes_of_a_towed_object_have_no_lag_and_less_noise_than_a_fix() -> None:
    """1 m per-axis noise, 1 Hz, target at 0.5 m/s: at 1 Hz ticks, 0.3 s after each fix,
    the along-track bias stays under 0.15 m (a first-order smoother of 2 s lags by
    0.5 * 2 = 1 m) and the RMS error is well under the 1.41 m of a single fix."""
    rng = np.random.default_rng(7)
    trk = TargetTracker(noise_m=1.0)
    along, err = [], []
    for k in range(600):
        t = float(k)
        tx, ty = 0.5 * t, 0.0
        trk.update(tx + rng.normal(0.0, 1.0), ty + rng.normal(0.0, 1.0), t)
        if k >= 30:
            x, y = trk.position(t + 0.3)
            along.append(x - 0.5 * (t + 0.3))
            err.append(math.hypot(x - 0.5 * (t + 0.3), y))
    assert abs(float(np.mean(along))) < 0.15
    assert float(np.sqrt(np.mean(np.square(err)))) < 0.8


def test_stale_bad_and_out_of_order_fixes_are_ignored() -> None:
    """NaN/inf and fixes not newer than the last are refused; the state is unchanged; a
    silent puck is extrapolated at most max_extrapolation_s."""
    trk = TargetTracker(noise_m=0.0, max_extrapolation_s=2.0)
    assert not trk.has_fix
    for k in range(5):
        trk.update(float(k), 0.0, float(k))
    before = trk.position(4.0)
    assert not trk.update(math.nan, 0.0, 5.0)
    assert not trk.update(0.0, math.inf, 5.0)
    assert not trk.update(100.0, 100.0, 3.0)  # older than the last fix
    assert not trk.update(100.0, 100.0, 4.0)  # same stamp
    assert trk.position(4.0) == before
    assert trk.position(60.0)[0] == pytest.approx(6.0, abs=1e-3)  # 4 m + 1 m/s * 2 s


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("noise_m", -1.0),
        ("accel_psd", 0.0),
        ("initial_speed_std", math.nan),
        ("max_extrapolation_s", -2.0),
    ],
)
def test_bad_parameters_are_refused_naming_the_field(field: str, value: float) -> None:
    kwargs: dict[str, Any] = {field: value}
    with pytest.raises(ConfigError, match=field):
        TargetTracker(**kwargs)


def _reference_update(
    x0: np.ndarray, cov: np.ndarray, z: tuple[float, float], dt: float, r: float, q: float
) -> tuple[np.ndarray, np.ndarray]:
    """One Kalman step with its matrices built anew (what the tracker computes)."""
    f = np.array(
        [[1.0, 0.0, dt, 0.0], [0.0, 1.0, 0.0, dt], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    )
    q11, q12, q22 = q * dt**3 / 3.0, q * dt**2 / 2.0, q * dt
    qm = np.array(
        [[q11, 0.0, q12, 0.0], [0.0, q11, 0.0, q12], [q12, 0.0, q22, 0.0], [0.0, q12, 0.0, q22]]
    )
    xp = f @ x0
    pp = f @ cov @ f.T + qm
    gain = pp[:, :2] @ np.linalg.inv(pp[:2, :2] + np.array([[r, 0.0], [0.0, r]]))
    x = xp + gain @ (np.array(z) - xp[:2])
    p = pp - gain @ pp[:2, :]
    return x, 0.5 * (p + p.T)


def test_update_matches_the_filter_built_anew_bit_for_bit() -> None:
    """The tracker reuses its transition and noise matrices between reports: its estimate
    and covariance are those of the filter with the matrices built anew, bit for bit, also
    after the report noise is changed."""
    rng = np.random.default_rng(4)
    trk = TargetTracker(noise_m=0.7)
    t = 0.0
    trk.update(1.0, 2.0, t)
    x, cov = trk.x.copy(), trk.cov.copy()
    for i in range(60):
        if i == 30:
            trk.noise_m = 1.3
        t_prev = t
        t += float(rng.uniform(0.2, 2.0))
        dt = t - t_prev  # as the tracker computes it
        z = (float(rng.normal(5.0, 3.0)), float(rng.normal(-2.0, 3.0)))
        assert trk.update(z[0], z[1], t)
        x, cov = _reference_update(x, cov, z, dt, trk.noise_m**2, trk.accel_psd)
        assert trk.x.tobytes() == x.tobytes()
        assert trk.cov.tobytes() == cov.tobytes()


def test_position_and_velocity_are_position_and_velocity() -> None:
    """The one-read pair equals position(t) and velocity, within and past the extrapolation."""
    tr = TargetTracker()
    for i in range(5):
        tr.update(1.0 + 0.3 * i, -2.0 + 0.1 * i * i, float(i))
    for t in (3.5, 4.0, 4.7, 9.0, 2.0):
        assert tr.position_and_velocity(t) == (tr.position(t), tr.velocity)


def test_position_std_is_the_covariance_extrapolated_as_the_position_is() -> None:
    """0 before a fix; the report's noise after the first; after a track, the square root
    of the largest eigenvalue of F P F^T + Q at the extrapolation (capped like position)."""
    trk = TargetTracker(noise_m=0.8)
    assert trk.position_std(0.0) == 0.0
    trk.update(0.0, 0.0, 0.0)
    assert trk.position_std(0.0) == pytest.approx(0.8)
    rng = np.random.default_rng(3)
    for k in range(1, 30):
        trk.update(0.4 * k + 0.8 * rng.normal(), 0.8 * rng.normal(), float(k))
    steady = trk.position_std(29.0)
    assert 0.2 < steady < 0.8  # better than one report
    for h in (0.5, 2.0):
        f = np.eye(4)
        f[0, 2] = f[1, 3] = h
        q = trk.accel_psd
        qm = np.zeros((4, 4))
        qm[0, 0] = qm[1, 1] = q * h**3 / 3.0
        qm[0, 2] = qm[1, 3] = qm[2, 0] = qm[3, 1] = q * h**2 / 2.0
        qm[2, 2] = qm[3, 3] = q * h
        pp = f @ trk.cov @ f.T + qm
        want = math.sqrt(np.linalg.eigvalsh(pp[:2, :2]).max())
        assert trk.position_std(29.0 + h) == pytest.approx(want, rel=1e-9)
    assert trk.position_std(29.0 + 2.0) > steady
    assert trk.position_std(29.0 + 10.0) == trk.position_std(29.0 + trk.max_extrapolation_s)


def _state(trk: TargetTracker) -> tuple[float, bytes, bytes]:
    return trk.t, trk.x.tobytes(), trk.cov.tobytes()


def test_update_all_gives_each_tracker_the_state_its_own_update_gives() -> None:
    """Twins (same parameters and state) take the first one's update; a tracker that
    differs (other noise, a missed report) is updated on its own. Every state after
    each report equals, bit for bit, that of a tracker fed the same reports alone."""
    rng = np.random.default_rng(3)
    group = [TargetTracker(noise_m=1.0), TargetTracker(noise_m=1.0), TargetTracker(noise_m=0.5)]
    alone = [TargetTracker(noise_m=1.0), TargetTracker(noise_m=1.0), TargetTracker(noise_m=0.5)]
    twin_steps = 0
    for k in range(60):
        x, y, t = float(rng.normal(5.0, 1.0)), float(rng.normal(-2.0, 1.0)), 0.9 * k
        if k == 20:  # the second tracker misses a report: no longer a twin of the first
            group[0].update(x, y, t)
            alone[0].update(x, y, t)
            continue
        twin_steps += group[1].same_state(group[0])
        update_all(group, x, y, t)
        for trk in alone:
            trk.update(x, y, t)
        for a, b in zip(group, alone, strict=True):
            assert _state(a) == _state(b)
        assert not group[2].same_state(group[0])
    assert twin_steps == 20  # twins until the missed report
    assert group[1].x is not group[0].x and group[1].cov is not group[0].cov
    update_all([], 0.0, 0.0, 100.0)  # nothing to update


def test_same_state_compares_parameters_and_state() -> None:
    a, b = TargetTracker(), TargetTracker()
    assert a.same_state(b)  # no fix yet (t is NaN in both)
    a.update(1.0, 2.0, 0.0)
    assert not a.same_state(b)
    b.update(1.0, 2.0, 0.0)
    assert a.same_state(b)
    assert not a.same_state(TargetTracker(accel_psd=0.01))
    c = TargetTracker(max_extrapolation_s=3.0)
    c.update(1.0, 2.0, 0.0)
    assert not a.same_state(c)
