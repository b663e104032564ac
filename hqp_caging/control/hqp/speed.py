"""How the HQP writes each vessel's speed bound |v_i| <= v_max (an HQP-only option).

NSB saturates the merged velocity onto the disk itself; the QP backends need
the disk as constraints, either as an inscribed polygon (linear rows, every
backend) or as an exact second-order cone (backends that take one). This
choice belongs to the HQP merger (:class:`~hqp_caging.control.hqp.HQPMerger`),
not to the shared :class:`~hqp_caging.control.merger.VelocityLimits`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from hqp_caging.errors import ConfigError

__all__ = ["DEFAULT_SPEED_BOUND", "SpeedBound", "SpeedModel"]

SpeedModel = Literal["polygon", "cone"]


@dataclass(frozen=True)
class SpeedBound:
    """The HQP's form of the speed disk |v_i| <= v_max.

    Attributes:
        speed_model: ``"polygon"`` (linear rows) or ``"cone"`` (an exact
            second-order cone, for backends that take one).
        polygon_sides: K, sides of the polygon inscribed in the disk; it lies
            inside the disk, so the bound always holds, at the price of at most
            ``v_max (1 - cos(pi/K))`` of reachable speed (1.9 % for K = 16).

    Raises:
        ConfigError: an unknown model, or fewer than 3 sides.
    """

    speed_model: SpeedModel = "polygon"
    polygon_sides: int = 16

    def __post_init__(self) -> None:
        if self.speed_model not in ("polygon", "cone"):
            raise ConfigError("speed_model", self.speed_model, "must be 'polygon' or 'cone'")
        sides = self.polygon_sides
        if not (isinstance(sides, int) and not isinstance(sides, bool) and sides >= 3):
            raise ConfigError("polygon_sides", sides, "must be an integer >= 3")

    @property
    def cone(self) -> bool:
        """Whether the bound is the exact cone."""
        return self.speed_model == "cone"


#: The polygon with 16 sides: what every backend takes.
DEFAULT_SPEED_BOUND = SpeedBound()
