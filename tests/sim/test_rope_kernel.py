"""The compiled rope kernel's own linear algebra: banded Cholesky against a dense solve."""

from __future__ import annotations

import numpy as np
import pytest

from hqp_caging.errors import StateError
from hqp_caging.sim._rope_kernel import _band_cholesky, _band_solve
from hqp_caging.sim.rope import RopeModel


def _band_spd(nd: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random SPD matrix of half-bandwidth 3 (dense) and its lower band storage."""
    b = np.zeros((nd, nd))
    for i in range(nd):
        for j in range(max(0, i - 3), i + 1):
            b[i, j] = rng.normal()
    a = b @ b.T  # half-bandwidth 6: keep the band of 3 and make it diagonally dominant
    a = np.where(np.abs(np.subtract.outer(np.arange(nd), np.arange(nd))) <= 3, a, 0.0)
    a += np.diag(np.abs(a).sum(axis=1) + 1.0)
    ab = np.zeros((4, nd))
    for r in range(4):
        for j in range(nd - r):
            ab[r, j] = a[j + r, j]
    return a, ab


@pytest.mark.parametrize("nd", [2, 7, 38])
def test_band_cholesky_solves_like_a_dense_solve(nd: int) -> None:
    """Factor + solve of a banded SPD system agrees with numpy's dense solve to 1e-12."""
    rng = np.random.default_rng(nd)
    a, ab = _band_spd(nd, rng)
    rhs = rng.normal(size=(nd, 3))
    x = rhs.copy()
    assert _band_cholesky(ab, nd) == 0
    _band_solve(ab, nd, x, 3)
    ref = np.linalg.solve(a, rhs)
    assert np.max(np.abs(x - ref)) < 1e-12 * max(1.0, float(np.max(np.abs(ref))))


def test_band_cholesky_reports_the_first_non_positive_pivot() -> None:
    """An indefinite matrix (or NaN) gives LAPACK-style info = order of the failing minor."""
    rng = np.random.default_rng(3)
    _, ab = _band_spd(8, rng)
    bad = ab.copy()
    bad[0, 5] = -1e6
    assert _band_cholesky(bad, 8) == 6
    nan = ab.copy()
    nan[0, 0] = np.nan
    assert _band_cholesky(nan, 8) == 1


def test_non_finite_rope_end_is_a_state_error() -> None:
    """A NaN end velocity is refused with a StateError naming the end; the nodes are untouched."""
    rope = RopeModel()
    before = rope.nodes.copy()
    with pytest.raises(StateError, match=r"rope\.end0"):
        rope.step(0.1, (0.0, 0.0, float("nan"), 0.0), (20.0, 0.0, 0.0, 0.0))
    with pytest.raises(StateError, match=r"rope\.end1"):
        rope.step(0.1, (0.0, 0.0, 0.0, 0.0), (20.0, float("inf"), 0.0, 0.0))
    assert np.array_equal(rope.nodes, before)
    rope.step(0.1, (0.0, 0.0, 0.0, 0.0), (20.0, 0.0, 0.0, 0.0))  # still usable
    assert np.all(np.isfinite(rope.nodes))
