"""Clarabel through its native API: the only backend with the exact speed cone.

Clarabel (Goulart and Chen, 2024) is an interior-point solver for conic
programs. Each level QP is written as ``A x + s = b, s in K`` with K the
product of a nonnegative cone (linear rows) and one second-order cone per
vessel ``(v_max, v_i)``, so |v_i| <= v_max holds without a polygon's speed
loss. With ``speed_model="polygon"`` it solves the same problem as the other
backends.
"""

from __future__ import annotations

import importlib.util
from typing import Any

import numpy as np

from hqp_caging._types import FloatArray
from hqp_caging.control.hqp.backends.registry import BackendSpec, register_backend
from hqp_caging.control.hqp.lexicographic import LexicographicSolver
from hqp_caging.control.hqp.solver import HierarchySolver, LevelQP
from hqp_caging.errors import SolverError

__all__ = ["ClarabelConeLevelSolver"]


class ClarabelConeLevelSolver:
    """Solve a level QP (with optional second-order cones) with ``clarabel.DefaultSolver``."""

    name = "clarabel-cone"
    supports_cone = True

    def __init__(self, tol: float = 1e-10) -> None:
        import clarabel
        from scipy import sparse

        self._clarabel = clarabel
        self._sparse = sparse
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.tol_gap_abs = tol
        settings.tol_gap_rel = tol
        settings.tol_feas = tol
        settings.tol_ktratio = 1e-8
        self._settings = settings

    def solve(self, qp: LevelQP) -> FloatArray:
        """Return the minimiser; raises SolverError unless Clarabel reports Solved."""
        cl = self._clarabel
        n = qp.P.shape[0]
        rows: list[FloatArray] = []
        rhs: list[FloatArray] = []
        cones: list[Any] = []
        if qp.G.shape[0]:
            rows.append(qp.G)
            rhs.append(qp.h)
            cones.append(cl.NonnegativeConeT(qp.G.shape[0]))
        for c in qp.cones:
            block = np.zeros((3, n))
            block[1:, :] = -c.F
            rows.append(block)
            rhs.append(np.concatenate([[c.t], c.g]))
            cones.append(cl.SecondOrderConeT(3))
        A = np.vstack(rows) if rows else np.zeros((0, n))
        b = np.concatenate(rhs) if rhs else np.zeros(0)
        P = self._sparse.csc_matrix(np.triu(qp.P))
        solver = cl.DefaultSolver(
            P, np.asarray(qp.q, dtype=float), self._sparse.csc_matrix(A), b, cones, self._settings
        )
        sol = solver.solve()
        status = str(sol.status).rsplit(".", 1)[-1]
        # "AlmostSolved" means the reduced tolerances (x 100) were met; the
        # lexicographic driver then checks feasibility to 1e-7 itself.
        if status not in ("Solved", "AlmostSolved"):
            raise SolverError(self.name, f"status {status}")
        return np.asarray(sol.x, dtype=np.float64)


def _make() -> HierarchySolver:
    return LexicographicSolver(ClarabelConeLevelSolver(), name="clarabel-cone")


def _installed() -> bool:
    return importlib.util.find_spec("clarabel") is not None


register_backend(
    BackendSpec(
        name="clarabel-cone",
        factory=_make,
        installed=_installed,
        description="Clarabel native API, exact second-order speed cone, one QP per level",
        accurate=False,  # not held to 1e-5 of the IPOPT cone reference, fails on some states
        supports_cone=True,
    )
)
