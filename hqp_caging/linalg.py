"""Small dense linear algebra used by the mergers (n = 4 variables).

Pseudo-inverses are damped near singularities (variable damping of Nakamura
and Chiaverini): with sigma_min the smallest singular value of J,

    J^+ = V diag(s_i / (s_i^2 + lambda^2)) U^T,
    lambda^2 = 0                                  if sigma_min >= eps,
    lambda^2 = (1 - (sigma_min/eps)^2) lambda_max^2  otherwise,

so J^+ is the exact Moore-Penrose inverse away from singular configurations
and stays bounded (|J^+| <= 1/(2 lambda_max)) at them: no NaN, no blow-up.
Null-space projectors use an orthonormal basis of the row space with a rank
tolerance, which is exact and idempotent.
"""

from __future__ import annotations

import math

import numpy as np

from hqp_caging._types import FloatArray

__all__ = ["RowBasis", "damped_pinv_apply", "null_space_basis"]

#: Singular values below this are damped.
DAMPING_EPS = 1e-3
#: Largest damping factor lambda_max.
DAMPING_MAX = 1e-2
#: Relative rank tolerance of the row-space bases.
RANK_TOL = 1e-9


def damped_pinv_apply(
    jac: FloatArray, x: FloatArray, eps: float = DAMPING_EPS, lam_max: float = DAMPING_MAX
) -> FloatArray:
    """Return J^+ x with variable damping (see module docstring).

    Args:
        jac: J, shape (m, n).
        x: right-hand side, shape (m,).
        eps: singular-value threshold below which damping starts.
        lam_max: largest damping factor.

    Returns:
        J^+ x, shape (n,).

    """
    if jac.shape[0] == 1:
        row = jac[0]
        s2 = float(row @ row)
        s = math.sqrt(s2)
        if s == 0.0:
            return np.zeros(jac.shape[1])
        lam2 = 0.0 if s >= eps else (1.0 - (s / eps) ** 2) * lam_max**2
        return row * (float(x[0]) / (s2 + lam2))
    u, s, vt = np.linalg.svd(jac, full_matrices=False)
    smin = float(s[-1])
    lam2 = 0.0 if smin >= eps else (1.0 - (smin / eps) ** 2) * lam_max**2
    denom = s * s + lam2
    inv = np.divide(s, denom, out=np.zeros_like(s), where=denom > 0.0)
    return np.asarray(vt.T @ (inv * (u.T @ x)), dtype=np.float64)


class RowBasis:
    """Incrementally built orthonormal basis Q of the row space of J_{1,k}.

    The null-space projector of the stacked Jacobian (paper eq. 5) is
    ``N_{1,k} = I - Q Q^T``; :meth:`project` applies it without forming it.
    """

    __slots__ = ("_n", "_rows")

    def __init__(self, n: int = 4) -> None:
        self._n = n
        self._rows: list[FloatArray] = []

    @property
    def rank(self) -> int:
        """Dimension of the row space spanned so far."""
        return len(self._rows)

    def project(self, v: FloatArray) -> FloatArray:
        """Return N v: the component of ``v`` orthogonal to every row added so far."""
        out = v.copy()
        for q in self._rows:
            out -= q * float(q @ out)
        return out

    def add(self, jac: FloatArray) -> None:
        """Add the rows of ``jac`` (Gram-Schmidt, twice for stability; rank-revealing)."""
        for row in jac:
            scale = float(np.linalg.norm(row))
            if scale == 0.0:
                continue
            w = self.project(self.project(row))
            nrm = float(np.linalg.norm(w))
            if nrm > RANK_TOL * max(1.0, scale) and len(self._rows) < self._n:
                self._rows.append(w / nrm)

    def copy(self) -> RowBasis:
        """Independent copy of the basis."""
        other = RowBasis(self._n)
        other._rows = list(self._rows)
        return other


def null_space_basis(mat: FloatArray, tol: float = RANK_TOL) -> FloatArray:
    """Orthonormal basis of the null space of ``mat`` (m x n), as columns (n x k)."""
    n = mat.shape[1]
    if mat.shape[0] == 0:
        return np.eye(n)
    _, s, vt = np.linalg.svd(mat, full_matrices=True)
    smax = float(s[0]) if s.size else 0.0
    rank = int(np.sum(s > tol * max(1.0, smax)))
    return np.asarray(vt[rank:].T.copy(), dtype=np.float64)
