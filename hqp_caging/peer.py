"""The message each vessel sends its peer, and the receiver's view of it.

The same message travels over the simulated lossy link
(:class:`hqp_caging.sim.link.SimLink`) and over UDP between real boats
(``boats``): the sender's position estimate, velocity, heading, supervisor
phase and readiness, a sequence number and the sender's timestamp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hqp_caging.supervisor import Phase, VesselInfo

__all__ = ["PeerMessage", "PeerTracker"]


@dataclass(frozen=True)
class PeerMessage:
    """State a vessel broadcasts to its peer.

    Attributes:
        sender: ``"port"`` or ``"starboard"``.
        seq: sequence number, increasing by one per message.
        stamp: sender's clock when the message was made [s].
        position: (x, y) [m], local frame.
        velocity: (vx, vy) [m/s].
        heading: yaw [rad], ENU.
        phase: sender's supervisor phase.
        ready: sender's estimator has data.
        attempt: sender's capture attempt (increased at each recapture).
    """

    sender: str
    seq: int
    stamp: float
    position: tuple[float, float]
    velocity: tuple[float, float]
    heading: float
    phase: Phase
    ready: bool
    attempt: int = 0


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
