"""Column layouts of recorded series that more than one layer reads.

The simulator writes them, the reports, logs and the boats' outputs read them;
keeping them here lets a reader know the layout without loading the simulator.
"""

from __future__ import annotations

__all__ = ["ROPE_RECORD_COLUMNS"]

#: One row of the rope and object record: time [s], end tensions and the
#: largest tension [N], rope length and end-to-end chord [m], the object's
#: position [m] and velocity [m/s] (ENU), and the rope-object contact force [N].
ROPE_RECORD_COLUMNS: tuple[str, ...] = (
    "t",
    "tension_port",
    "tension_starboard",
    "tension_max",
    "length",
    "chord",
    "object_x",
    "object_y",
    "object_vx",
    "object_vy",
    "contact_force",
)
