"""Boat configuration: driver, command path, safety limits, link checks (TOML).

The mission itself comes from the scenario file (shared by both boats); this
file holds what is specific to running on a vehicle. Every key is optional:

```toml
[driver]
command = "setpoint"        # "setpoint" (GUIDED) | "manual_control" | "rc_override" (MANUAL)
arm = true                  # switch mode and arm at start
disarm_on_exit = true
source_system = 245         # this node's MAVLink system id (set SYSID_MYGCS to it)
target_system = 0           # autopilot system id; 0: the first one heard
connect_timeout_s = 30.0    # wall time to wait for the autopilot
setpoint_rate_hz = 4.0      # resend rate of setpoints/overrides (> 1 / 3 s guided timeout)
signing_key = ""            # MAVLink 2 signing key file ("" = unsigned)

[driver.stream_rates_hz]    # telemetry requested with SET_MESSAGE_INTERVAL
GLOBAL_POSITION_INT = 10.0
ATTITUDE = 10.0
VFR_HUD = 4.0
SYSTEM_TIME = 1.0
GPS_RAW_INT = 2.0

[safety]                    # see boats.safety.SafetyConfig
link_timeout_s = 2.0
gps_loss_s = 3.0
fence_radius_m = 300.0
fence_center = [0.0, 0.0]
fence_polygon = []          # [[lat, lon], ...]

[link]
max_age_s = 2.0             # older peer datagrams are stale
max_future_s = 1.0          # clock-skew bound
```

Errors raise :class:`~hqp_caging.errors.ConfigError` naming the dotted field.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from boats.driver import CommandMode
from boats.safety import SafetyConfig
from hqp_caging.errors import ConfigError

__all__ = ["BoatConfig", "DriverConfig", "LinkCheckConfig", "load_boat_config"]

_DEFAULT_STREAMS = {
    "GLOBAL_POSITION_INT": 10.0,
    "ATTITUDE": 10.0,
    "VFR_HUD": 4.0,
    "SYSTEM_TIME": 1.0,
    "GPS_RAW_INT": 2.0,
}


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class DriverConfig(_Model):
    """Vehicle connection and command path (see the module docstring)."""

    command: Literal["setpoint", "manual_control", "rc_override"] = "setpoint"
    arm: bool = True
    disarm_on_exit: bool = True
    source_system: int = Field(default=245, ge=1, le=255)
    source_component: int = Field(default=191, ge=1, le=255)
    target_system: int = Field(default=0, ge=0, le=255)
    connect_timeout_s: float = Field(default=30.0, gt=0.0)
    setpoint_rate_hz: float = Field(default=4.0, gt=0.34)
    signing_key: str = ""
    stream_rates_hz: dict[str, float] = Field(default_factory=lambda: dict(_DEFAULT_STREAMS))
    baud: int = Field(default=57600, gt=0)

    @property
    def command_mode(self) -> CommandMode:
        """The command path as an enum."""
        return CommandMode(self.command)


class LinkCheckConfig(_Model):
    """Freshness bounds of the peer link [s]."""

    max_age_s: float = Field(default=2.0, gt=0.0)
    max_future_s: float = Field(default=1.0, ge=0.0)


class BoatConfig(_Model):
    """Everything specific to one vehicle."""

    driver: DriverConfig = DriverConfig()
    safety: SafetyConfig = SafetyConfig()
    link: LinkCheckConfig = LinkCheckConfig()


def parse_boat_config(data: dict[str, Any]) -> BoatConfig:
    """Validate a parsed boat configuration.

    Raises:
        ConfigError: naming the first invalid field.
    """
    try:
        return BoatConfig.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(x) for x in first["loc"]) or "config"
        msg = str(first["msg"]).removeprefix("Value error, ")
        raise ConfigError(loc, first.get("input"), msg) from None


def load_boat_config(path: str | Path | None) -> BoatConfig:
    """Read a boat configuration TOML (None: defaults).

    Raises:
        ConfigError: unreadable file, invalid TOML or invalid field.
    """
    if path is None:
        return BoatConfig()
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except OSError as exc:
        raise ConfigError("--config", str(p), f"cannot read file: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("--config", str(p), f"invalid TOML: {exc}") from None
    return parse_boat_config(data)
