"""Exceptions of the boat-side code, under the project's root :class:`HqpCagingError`.

Configuration mistakes raise :class:`hqp_caging.errors.ConfigError` (the command
line prints one line and exits with status 2); run-time failures of the
autopilot connection raise :class:`DriverError`; a rejected peer packet is a
:class:`PacketError`, which the link catches and counts (it never reaches the
node's loop).
"""

from __future__ import annotations

from hqp_caging.errors import HqpCagingError

__all__ = ["BoatError", "DriverError", "PacketError"]


class BoatError(HqpCagingError):
    """Root of the errors raised by :mod:`boats`."""


class DriverError(BoatError, RuntimeError):
    """The vehicle did not answer or refused a request.

    Attributes:
        action: what was attempted, e.g. ``"arm"`` or ``"connect"``.
        reason: why it failed.
    """

    def __init__(self, action: str, reason: str) -> None:
        self.action = action
        self.reason = reason
        super().__init__(f"driver.{action}: {reason}")


class PacketError(BoatError, ValueError):
    """A peer-link datagram was rejected.

    Attributes:
        reason: one of the counters of :class:`boats.link.LinkStats`
            (``"truncated"``, ``"oversized"``, ``"malformed"``, ``"forged"``, ...).
        detail: human-readable detail.
    """

    def __init__(self, reason: str, detail: str = "") -> None:
        self.reason = reason
        self.detail = detail
        super().__init__(f"{reason}: {detail}" if detail else reason)
