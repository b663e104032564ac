"""Supervisor phases and the mission order, shared by every layer and the boats' link."""

from __future__ import annotations

import enum

__all__ = ["MISSION_ORDER", "MOVING_PHASES", "Phase", "peer_is_ahead"]


class Phase(enum.IntEnum):
    """Supervisor states; the integer order of the first six is the mission order.

    ``EMERGENCY`` (the rope would twist) and ``HOLD`` (the peer is lost) are
    off the mission order: a vessel enters them from any moving phase and
    leaves them back into it.
    """

    INIT = 0
    APPROACH = 1
    OVERTAKE = 2
    TRANSPORT = 3
    RELEASE = 4
    DONE = 5
    EMERGENCY = 10
    HOLD = 11

    @property
    def in_mission_order(self) -> bool:
        """Whether this phase is on the mission order (not EMERGENCY or HOLD)."""
        return self in MISSION_ORDER


#: The mission order, first to last.
MISSION_ORDER: tuple[Phase, ...] = (
    Phase.INIT,
    Phase.APPROACH,
    Phase.OVERTAKE,
    Phase.TRANSPORT,
    Phase.RELEASE,
    Phase.DONE,
)

#: Phases in which the formation moves towards the object or the goal.
MOVING_PHASES: tuple[Phase, ...] = (Phase.APPROACH, Phase.OVERTAKE, Phase.TRANSPORT)


def peer_is_ahead(own: Phase, own_attempt: int, peer: Phase, peer_attempt: int) -> bool:
    """Whether a peer's report is later than this vessel's state: the synchronisation rule.

    A vessel follows its peer when both are on the mission order, this vessel
    has left INIT, and the peer's (capture attempt, phase) is later than its
    own: a later phase of the same attempt, or any phase of a later attempt
    (a recapture or a new pass the peer has started).
    """
    return (
        own in MISSION_ORDER
        and peer in MISSION_ORDER
        and own is not Phase.INIT
        and (peer_attempt, peer) > (own_attempt, own)
    )
