"""The floating line that joins the two sterns: the one source of its figures.

The simulator's rope model (:class:`hqp_caging.sim.rope.RopeConfig`), the
scenario file's ``[rope]`` table and the supervisor (which judges the caged
region on the rope's reach) all take their defaults from :data:`ROPE_LINE`.
"""

from __future__ import annotations

from dataclasses import dataclass

from hqp_caging.errors import require_positive

__all__ = ["ROPE_LINE", "RopeLine"]


@dataclass(frozen=True)
class RopeLine:
    """A floating line as bought.

    Attributes:
        length_m: rest length L [m] (the paper's rope: 20 m).
        segments: lumped-mass segments N the simulator splits it into [-].
        diameter_m: line diameter d [m].
        mass_per_length_kg_m: mass per metre mu [kg/m] (floats while
            mu < rho_water pi d^2 / 4).
        axial_stiffness_n: EA [N], tension per unit strain.
    """

    length_m: float = 20.0
    segments: int = 20
    diameter_m: float = 0.006
    mass_per_length_kg_m: float = 0.012
    axial_stiffness_n: float = 1.0e4

    def __post_init__(self) -> None:
        require_positive("rope.length_m", self.length_m)
        require_positive("rope.diameter_m", self.diameter_m)
        require_positive("rope.mass_per_length_kg_m", self.mass_per_length_kg_m)
        require_positive("rope.axial_stiffness_n", self.axial_stiffness_n)


#: The mission's line: 20 m of 6 mm floating polypropylene, 12 g/m.
ROPE_LINE = RopeLine()
