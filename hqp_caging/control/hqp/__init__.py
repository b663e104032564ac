"""Lexicographic QP task hierarchy (HQP): problem, backends, fallback chain.

The names below load their module on first use, so importing a light
submodule (``hqp_caging.control.hqp.speed``, the HQP merger's options) loads
no QP solver.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from hqp_caging._lazy import lazy_getattr

if TYPE_CHECKING:
    from hqp_caging.control.hqp.backends import (
        DEFAULT_BACKEND,
        available_backends,
        default_chain,
        get_backend,
    )
    from hqp_caging.control.hqp.lexicographic import LexicographicSolver
    from hqp_caging.control.hqp.merger import HQPMerger
    from hqp_caging.control.hqp.problem import HierarchicalProblem, Level, build_problem
    from hqp_caging.control.hqp.reference import solve_reference
    from hqp_caging.control.hqp.speed import SpeedBound

_LAZY = {
    "DEFAULT_BACKEND": "hqp_caging.control.hqp.backends",
    "available_backends": "hqp_caging.control.hqp.backends",
    "default_chain": "hqp_caging.control.hqp.backends",
    "get_backend": "hqp_caging.control.hqp.backends",
    "LexicographicSolver": "hqp_caging.control.hqp.lexicographic",
    "HQPMerger": "hqp_caging.control.hqp.merger",
    "HierarchicalProblem": "hqp_caging.control.hqp.problem",
    "Level": "hqp_caging.control.hqp.problem",
    "build_problem": "hqp_caging.control.hqp.problem",
    "solve_reference": "hqp_caging.control.hqp.reference",
    "SpeedBound": "hqp_caging.control.hqp.speed",
}

__all__ = [
    "DEFAULT_BACKEND",
    "HQPMerger",
    "HierarchicalProblem",
    "Level",
    "LexicographicSolver",
    "SpeedBound",
    "available_backends",
    "build_problem",
    "default_chain",
    "get_backend",
    "solve_reference",
]


__getattr__ = lazy_getattr(__name__, _LAZY)
