"""Helpers of the merger tests: a merge result's every field, and varied hard limits."""

from __future__ import annotations

from hqp_caging.control.merger import MergeResult, VelocityLimits


def result_fields(res: MergeResult) -> tuple[object, ...]:
    """Every field of ``res``, the velocity as bytes (for bit-for-bit comparisons)."""
    return (
        res.v.tobytes(),
        res.v.dtype,
        res.merger,
        res.backend,
        res.active,
        res.saturated,
        res.fallbacks,
        list(res.residuals.items()),
    )


def varied_limits(i: int) -> VelocityLimits:
    """The ``i``-th of a cycle of speed bounds, backward axes and tolerances."""
    return VelocityLimits(
        v_max=0.5 + 0.25 * (i % 4),
        backward_axis=None if i % 3 == 0 else 0.7 * i,
        backward_tolerance=0.01 * (i % 2),
    )
