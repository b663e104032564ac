"""The message each vessel sends its peer.

The same message travels over the simulated lossy link
(:class:`hqp_caging.sim.link.SimLink`) and over UDP between real boats
(``boats.link``): the sender's position estimate, velocity, heading,
supervisor phase and readiness, a sequence number and the sender's timestamp.
"""

from __future__ import annotations

from dataclasses import dataclass

from hqp_caging._types import fast_init
from hqp_caging.interfaces.phase import Phase

__all__ = ["PeerMessage"]


@fast_init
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
