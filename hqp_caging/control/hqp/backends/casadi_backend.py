"""CasADi formulation of the level QPs, for cross-checks.

Each level QP is handed to CasADi's ``conic`` interface (plugin qrqp by
default, CasADi's own active-set method, independent of the qpsolvers
stack; qpOASES and others by name). Solvers are cached per problem shape,
since CasADi fixes sparsity at construction.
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

__all__ = ["CasadiLevelSolver"]


_DEFAULT_OPTIONS: dict[str, dict[str, Any]] = {
    "qrqp": {
        "print_iter": False,
        "print_header": False,
        "print_info": False,
        "error_on_fail": False,
    },
    "qpoases": {"printLevel": "none", "error_on_fail": False},
}


class CasadiLevelSolver:
    """Solve a level QP with ``casadi.conic``.

    Args:
        plugin: CasADi conic plugin (``"qpoases"``, ``"osqp"``, ``"highs"`` ...).
        options: plugin options.
    """

    supports_cone = False

    def __init__(
        self, plugin: str = "qrqp", options: dict[str, Any] | None = None, cache: bool = True
    ) -> None:
        import casadi

        self._ca = casadi
        self.name = f"casadi-{plugin}"
        self.plugin = plugin
        self.options: dict[str, Any] = dict(
            _DEFAULT_OPTIONS.get(plugin, {}) if options is None else options
        )
        self.cache = cache
        self._cache: dict[tuple[int, int], Any] = {}

    def _build(self, n: int, m: int) -> Any:
        ca = self._ca
        spec = {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)}
        return ca.conic(f"hqp_{n}_{m}", self.plugin, spec, self.options)

    def _solver(self, n: int, m: int) -> Any:
        key = (n, m)
        if key not in self._cache:
            self._cache[key] = self._build(n, m)
        return self._cache[key]

    def solve(self, qp: LevelQP) -> FloatArray:
        """Return the minimiser; raises SolverError if CasADi reports failure."""
        if qp.cones:
            raise SolverError(self.name, "second-order cones are not supported")
        n, m = qp.P.shape[0], qp.G.shape[0]
        solver = self._solver(n, m) if self.cache else self._build(n, m)
        # Explicit cold-start guesses: a cached qpOASES instance otherwise
        # starts from the previous problem's working set and can
        # report success on a wrong answer.
        args: dict[str, Any] = {"h": qp.P, "g": qp.q, "x0": np.zeros(n), "lam_x0": np.zeros(n)}
        if m:
            args.update(a=qp.G, lba=np.full(m, -np.inf), uba=qp.h, lam_a0=np.zeros(m))
        out = solver(**args)
        stats = solver.stats()
        if not stats.get("success", False):
            raise SolverError(self.name, f"status {stats.get('return_status', '?')}")
        return np.asarray(out["x"], dtype=np.float64).reshape(-1)


def _make() -> HierarchySolver:
    return LexicographicSolver(CasadiLevelSolver("qrqp"), name="casadi")


def _installed() -> bool:
    if importlib.util.find_spec("casadi") is None:
        return False
    import casadi

    return bool(casadi.has_conic("qrqp"))


register_backend(
    BackendSpec(
        name="casadi",
        factory=_make,
        installed=_installed,
        description="CasADi conic/qrqp (CasADi's active-set QP), one QP per level (cross-check)",
    )
)
