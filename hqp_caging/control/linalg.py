"""Small dense linear algebra of the mergers (n = 4 variables), on plain floats.

Pseudo-inverses are damped near singularities (variable damping of Nakamura
and Chiaverini): with sigma_min the smallest singular value of J,

    J^+ = J^T (J J^T + lambda^2 I)^-1 = V diag(s_i / (s_i^2 + lambda^2)) U^T,
    lambda^2 = 0                                      if sigma_min >= eps,
    lambda^2 = (1 - (sigma_min/eps)^2) lambda_max^2   otherwise,

so J^+ is the exact Moore-Penrose inverse away from singular configurations
and stays bounded (|J^+| <= 1/(2 lambda_max)) at them: no NaN, no blow-up.
Null-space projectors use an orthonormal basis of the row space built with a
rank tolerance, which is exact and idempotent.

At n = 4 a numpy call costs more than the arithmetic it saves, so the hot
paths work on tuples; larger blocks fall back to numpy's SVD.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from hqp_caging._types import FloatArray

__all__ = ["RowBasis", "Vec", "damped_pinv_apply", "extend_basis", "null_space_basis"]

#: A vector of plain floats.
Vec = tuple[float, ...]

#: Singular values below this are damped.
DAMPING_EPS = 1e-3
#: Largest damping factor lambda_max.
DAMPING_MAX = 1e-2
#: Relative rank tolerance of the row-space bases.
RANK_TOL = 1e-9


def _dot(a: Sequence[float], b: Sequence[float]) -> float:
    if len(a) == 4:
        return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
    return sum([x * y for x, y in zip(a, b, strict=False)])


def _damping(smin: float, eps: float, lam_max: float) -> float:
    return 0.0 if smin >= eps else (1.0 - (smin / eps) ** 2) * lam_max**2


def damped_pinv_apply(
    rows: Sequence[Sequence[float]],
    x: Sequence[float],
    eps: float = DAMPING_EPS,
    lam_max: float = DAMPING_MAX,
) -> Vec:
    """Return J^+ x with variable damping (see module docstring).

    Args:
        rows: the rows of J (m rows of equal length n).
        x: right-hand side (m,).
        eps: singular-value threshold below which damping starts.
        lam_max: largest damping factor.

    Returns:
        J^+ x (n,).
    """
    m = len(rows)
    n = len(rows[0])
    if m == 1:
        row = rows[0]
        s2 = _dot(row, row)
        if s2 == 0.0:
            return (0.0,) * n
        k = x[0] / (s2 + _damping(math.sqrt(s2), eps, lam_max))
        return tuple([k * a for a in row])
    if m == 2:
        r0, r1 = rows
        g00, g01, g11 = _dot(r0, r0), _dot(r0, r1), _dot(r1, r1)
        half_tr = 0.5 * (g00 + g11)
        disc = math.sqrt(max(half_tr * half_tr - (g00 * g11 - g01 * g01), 0.0))
        smin = math.sqrt(max(half_tr - disc, 0.0))
        lam2 = _damping(smin, eps, lam_max)
        a, b, d = g00 + lam2, g01, g11 + lam2
        det = a * d - b * b
        if det <= 0.0:  # J = 0
            return (0.0,) * n
        y0 = (d * x[0] - b * x[1]) / det
        y1 = (a * x[1] - b * x[0]) / det
        return tuple([y0 * p + y1 * q for p, q in zip(r0, r1, strict=False)])
    jac = np.asarray(rows, dtype=np.float64)
    u, s, vt = np.linalg.svd(jac, full_matrices=False)
    lam2 = _damping(float(s[-1]), eps, lam_max)
    denom = s * s + lam2
    inv = np.divide(s, denom, out=np.zeros_like(s), where=denom > 0.0)
    return tuple(float(c) for c in vt.T @ (inv * (u.T @ np.asarray(x, dtype=np.float64))))


class RowBasis:
    """Incrementally built orthonormal basis Q of the row space of J_{1,k} (n = 4).

    The null-space projector of the stacked Jacobian (paper eq. 5) is
    ``N_{1,k} = I - Q Q^T``; :meth:`project` applies it without forming it.
    """

    __slots__ = ("_rows",)

    def __init__(self) -> None:
        self._rows: list[Vec] = []

    @property
    def rank(self) -> int:
        """Dimension of the row space spanned so far."""
        return len(self._rows)

    @property
    def rows(self) -> list[Vec]:
        """The orthonormal rows (do not modify)."""
        return self._rows

    def copy(self) -> RowBasis:
        """Independent copy of the basis."""
        other = RowBasis()
        other._rows = list(self._rows)
        return other

    def project(self, v: Sequence[float]) -> Vec:
        """Return N v: the component of ``v`` orthogonal to every row added so far."""
        a0, a1, a2, a3 = v
        for q0, q1, q2, q3 in self._rows:
            c = q0 * a0 + q1 * a1 + q2 * a2 + q3 * a3
            a0 -= c * q0
            a1 -= c * q1
            a2 -= c * q2
            a3 -= c * q3
        return (a0, a1, a2, a3)

    def add(self, rows: Sequence[Sequence[float]]) -> None:
        """Add rows (Gram-Schmidt, re-projected on cancellation; rank-revealing)."""
        extend_basis(self._rows, rows)


def extend_basis(basis: list[Vec], rows: Iterable[Sequence[float]]) -> None:
    """Add ``rows`` (4 floats each) to an orthonormal row basis, in place.

    Gram-Schmidt, re-projected on cancellation ("twice is enough"); a row
    whose remainder is below :data:`RANK_TOL` (relative) adds nothing, so
    ``len(basis)`` is the rank of the rows added so far.
    """
    for r0, r1, r2, r3 in rows:
        scale2 = r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3
        if scale2 == 0.0 or len(basis) >= 4:
            continue
        w0, w1, w2, w3 = r0, r1, r2, r3
        for q0, q1, q2, q3 in basis:
            c = q0 * w0 + q1 * w1 + q2 * w2 + q3 * w3
            w0 -= c * q0
            w1 -= c * q1
            w2 -= c * q2
            w3 -= c * q3
        nrm2 = w0 * w0 + w1 * w1 + w2 * w2 + w3 * w3
        if nrm2 < 0.5 * scale2:  # cancellation: project again
            for q0, q1, q2, q3 in basis:
                c = q0 * w0 + q1 * w1 + q2 * w2 + q3 * w3
                w0 -= c * q0
                w1 -= c * q1
                w2 -= c * q2
                w3 -= c * q3
            nrm2 = w0 * w0 + w1 * w1 + w2 * w2 + w3 * w3
        nrm = math.sqrt(nrm2)
        s = math.sqrt(scale2)
        if nrm > RANK_TOL * (s if s > 1.0 else 1.0):
            basis.append((w0 / nrm, w1 / nrm, w2 / nrm, w3 / nrm))


def null_space_basis(mat: FloatArray, tol: float = RANK_TOL) -> FloatArray:
    """Orthonormal basis of the null space of ``mat`` (m x n), as columns (n x k)."""
    n = mat.shape[1]
    if mat.shape[0] == 0:
        return np.eye(n)
    _, s, vt = np.linalg.svd(mat, full_matrices=True)
    sv = s.tolist()
    cut = tol * max(1.0, sv[0] if sv else 0.0)
    rank = sum([x > cut for x in sv])
    return np.asarray(vt[rank:].T.copy(), dtype=np.float64)
