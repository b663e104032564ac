"""Simulated boat-to-boat radio link: rate, latency, jitter, loss, silence.

Each direction is a queue of messages with a delivery time
``t_send + latency + |N(0, jitter)|``; a message is lost with probability
``loss``; a vessel configured as silent stops sending after
``silence_after_s``. Messages may arrive out of order; the receiver's
:class:`~hqp_caging.mission.peer.PeerTracker` drops stale ones. Seeded.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.peer import PeerMessage

__all__ = ["SimLink"]


class SimLink:
    """Two-way lossy, delayed channel between ``port`` and ``starboard``.

    Args:
        latency_s: mean one-way delay [s].
        jitter_s: standard deviation of the extra delay [s] (half-normal).
        loss: probability that a message is lost [0, 1).
        silence_after_s: time after which ``silent_vessel`` stops sending [s] (None: never).
        silent_vessel: which vessel goes silent.
        seed: seed of the loss and jitter draws.
    """

    def __init__(
        self,
        latency_s: float = 0.1,
        jitter_s: float = 0.05,
        loss: float = 0.0,
        silence_after_s: float | None = None,
        silent_vessel: str = "starboard",
        seed: int | np.random.SeedSequence | None = 0,
    ) -> None:
        if not (math.isfinite(latency_s) and latency_s >= 0.0):
            raise ConfigError("link.latency_s", latency_s, "must be >= 0 [s]")
        if not (math.isfinite(jitter_s) and jitter_s >= 0.0):
            raise ConfigError("link.jitter_s", jitter_s, "must be >= 0 [s]")
        if not 0.0 <= loss < 1.0:
            raise ConfigError("link.loss", loss, "must be in [0, 1)")
        self.latency_s = latency_s
        self.jitter_s = jitter_s
        self.loss = loss
        self.silence_after_s = silence_after_s
        self.silent_vessel = silent_vessel
        self._rng = np.random.default_rng(seed)
        self._queues: dict[str, list[tuple[float, int, PeerMessage]]] = {
            "port": [],
            "starboard": [],
        }
        self._count = 0
        self.sent = 0
        self.lost = 0
        self.delivered = 0

    def send(self, t: float, msg: PeerMessage) -> None:
        """Send ``msg`` from ``msg.sender`` to the other vessel at time ``t`` [s]."""
        if (
            self.silence_after_s is not None
            and msg.sender == self.silent_vessel
            and t >= self.silence_after_s
        ):
            return
        self.sent += 1
        if self.loss > 0.0 and self._rng.random() < self.loss:
            self.lost += 1
            return
        delay = self.latency_s + (
            abs(self._rng.normal(0.0, self.jitter_s)) if self.jitter_s else 0.0
        )
        dest = "starboard" if msg.sender == "port" else "port"
        self._count += 1
        heapq.heappush(self._queues[dest], (t + delay, self._count, msg))

    def receive(self, receiver: str, t: float) -> list[PeerMessage]:
        """Messages for ``receiver`` delivered by time ``t`` [s], in arrival order."""
        q = self._queues[receiver]
        out: list[PeerMessage] = []
        while q and q[0][0] <= t:
            out.append(heapq.heappop(q)[2])
        self.delivered += len(out)
        return out
