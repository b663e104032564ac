"""Simulated link and peer tracking."""

from __future__ import annotations

import math

import pytest

from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.peer import PeerMessage
from hqp_caging.interfaces.phase import Phase
from hqp_caging.mission.peer import PeerTracker
from hqp_caging.sim.link import SimLink


def msg(seq: int, t: float, sender: str = "port", x: float = 0.0) -> PeerMessage:
    return PeerMessage(sender, seq, t, (x, 1.0), (0.5, 0.0), 0.3, Phase.APPROACH, True)


def test_latency_delays_delivery() -> None:
    """A message sent at t arrives at t + latency, not before."""
    link = SimLink(latency_s=0.5, jitter_s=0.0)
    link.send(1.0, msg(1, 1.0))
    assert link.receive("starboard", 1.49) == []
    assert [m.seq for m in link.receive("starboard", 1.5)] == [1]
    assert link.receive("port", 2.0) == []


def test_loss_rate_matches_configuration() -> None:
    """With 30 % loss about 30 % of 2000 messages are lost (seeded)."""
    link = SimLink(latency_s=0.0, jitter_s=0.0, loss=0.3, seed=4)
    for k in range(2000):
        link.send(k * 0.5, msg(k, k * 0.5))
    assert link.lost / link.sent == pytest.approx(0.3, abs=0.03)
    assert len(link.receive("starboard", 1e9)) == link.sent - link.lost


def test_silent_vessel_stops_sending() -> None:
    """After silence_after_s the silent vessel's messages are not sent at all."""
    link = SimLink(latency_s=0.0, jitter_s=0.0, silence_after_s=10.0, silent_vessel="port")
    link.send(9.0, msg(1, 9.0))
    link.send(11.0, msg(2, 11.0))
    link.send(11.0, msg(1, 11.0, sender="starboard"))
    assert [m.seq for m in link.receive("starboard", 20.0)] == [1]
    assert len(link.receive("port", 20.0)) == 1


def test_tracker_drops_old_duplicate_and_invalid_messages() -> None:
    """Out-of-order, duplicate and NaN messages are dropped and counted."""
    tr = PeerTracker()
    assert tr.receive(msg(5, 1.0), 1.1)
    assert not tr.receive(msg(4, 0.9), 1.2)
    assert not tr.receive(msg(5, 1.0), 1.2)
    assert not tr.receive(msg(6, 1.5, x=math.nan), 1.6)
    assert (tr.dropped_old, tr.dropped_bad, tr.accepted) == (2, 1, 1)
    info = tr.info(2.0)
    assert info is not None
    assert info.age_s == pytest.approx(1.0)
    assert tr.silent_for(3.1) == pytest.approx(2.0)


def test_bad_link_parameters_name_the_field() -> None:
    """Negative latency or loss >= 1 is a ConfigError on the field."""
    with pytest.raises(ConfigError, match=r"link\.latency_s"):
        SimLink(latency_s=-1.0)
    with pytest.raises(ConfigError, match=r"link\.loss"):
        SimLink(loss=1.0)
