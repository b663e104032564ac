"""Lexicographic QP task hierarchy (HQP): problem, backends, fallback chain."""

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

__all__ = [
    "DEFAULT_BACKEND",
    "HQPMerger",
    "HierarchicalProblem",
    "Level",
    "LexicographicSolver",
    "available_backends",
    "build_problem",
    "default_chain",
    "get_backend",
    "solve_reference",
]
