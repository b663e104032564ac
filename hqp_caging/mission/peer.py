"""The receiver's view of the peer: the latest valid :class:`PeerMessage`."""

from __future__ import annotations

import math

from hqp_caging.interfaces.peer import PeerMessage
from hqp_caging.mission.supervisor import VesselInfo

__all__ = ["PeerMessage", "PeerTracker"]


class PeerTracker:
    """Keeps the latest peer message and turns it into a :class:`VesselInfo`.

    Out-of-order (older sequence number) and duplicate messages are dropped
    and counted; NaN or infinite fields are rejected and counted.
    """

    def __init__(self) -> None:
        self.latest: PeerMessage | None = None
        self.received_at = -math.inf
        self.dropped_old = 0
        self.dropped_bad = 0
        self.accepted = 0

    def receive(self, msg: PeerMessage, now: float) -> bool:
        """Take ``msg`` received at ``now`` [s]; returns whether it was accepted."""
        values = (*msg.position, *msg.velocity, msg.heading, msg.stamp)
        if not all(math.isfinite(x) for x in values):
            self.dropped_bad += 1
            return False
        if self.latest is not None and msg.seq <= self.latest.seq:
            self.dropped_old += 1
            return False
        self.latest = msg
        self.received_at = now
        self.accepted += 1
        return True

    def silent_for(self, now: float) -> float:
        """Time since the last accepted message [s] (inf if none)."""
        return now - self.received_at

    def info(self, now: float) -> VesselInfo | None:
        """The peer as the supervisor sees it (age = now - sender stamp)."""
        m = self.latest
        if m is None:
            return None
        return VesselInfo(
            position=m.position,
            velocity=m.velocity,
            heading=m.heading,
            phase=m.phase,
            ready=m.ready,
            age_s=max(now - m.stamp, 0.0),
            attempt=m.attempt,
        )
