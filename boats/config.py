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
signing_key = ""            # MAVLink 2 signing key file (required unless --insecure-mavlink)
target_systems = []         # system ids besides the autopilot's allowed to send FOLLOW_TARGET

[driver.stream_rates_hz]    # telemetry requested with SET_MESSAGE_INTERVAL
GLOBAL_POSITION_INT = 10.0
ATTITUDE = 10.0
VFR_HUD = 4.0
SYSTEM_TIME = 1.0
GPS_RAW_INT = 2.0

[safety]                    # see boats.safety.SafetyConfig
link_timeout_s = 2.0
gps_loss_s = 3.0            # age of the last 3D fix (GPS_RAW_INT must stream faster)
fence_radius_m = 300.0
fence_center = [0.0, 0.0]
fence_polygon = []          # [[lat, lon], ...]
fence_lookahead_s = 2.0     # setpoints that would leave the fence within this are refused
peer_wait_s = 60.0          # armed and never heard the peer this long: stop and disarm

[link]
max_age_s = 2.0             # older peer datagrams are stale
max_future_s = 1.0          # clock-skew bound
max_peer_speed_mps = 5.0    # faster peer reports are implausible
max_peer_jump_m = 25.0      # on top of max speed x elapsed time since the last report
area_radius_m = 1000.0      # peer positions further from the origin are implausible
```

Errors raise :class:`~hqp_caging.errors.ConfigError` naming the dotted field.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    StrictStr,
    ValidationError,
    model_validator,
)

from boats.driver import CommandMode
from boats.link import PeerLimits
from boats.safety import SafetyConfig
from hqp_caging.app.scenario import load_toml, strict_numbers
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
    arm: StrictBool = True
    disarm_on_exit: StrictBool = True
    source_system: int = Field(default=245, ge=1, le=255)
    source_component: int = Field(default=191, ge=1, le=255)
    target_system: int = Field(default=0, ge=0, le=255)
    connect_timeout_s: float = Field(default=30.0, gt=0.0)
    setpoint_rate_hz: float = Field(default=4.0, gt=0.34)
    signing_key: StrictStr = ""
    target_systems: tuple[int, ...] = ()
    stream_rates_hz: dict[str, float] = Field(default_factory=lambda: dict(_DEFAULT_STREAMS))
    baud: int = Field(default=57600, gt=0)

    @property
    def command_mode(self) -> CommandMode:
        """The command path as an enum."""
        return CommandMode(self.command)

    @model_validator(mode="after")
    def _ids(self) -> DriverConfig:
        if any(not 1 <= i <= 255 for i in self.target_systems):
            raise ValueError("target_systems are MAVLink system ids, 1-255")
        return self


class LinkCheckConfig(_Model):
    """Freshness [s] and plausibility bounds of the peer link (see :class:`PeerLimits`)."""

    max_age_s: float = Field(default=2.0, gt=0.0)
    max_future_s: float = Field(default=1.0, ge=0.0)
    max_peer_speed_mps: float = Field(default=PeerLimits.max_speed_mps, gt=0.0)
    max_peer_jump_m: float = Field(default=PeerLimits.max_jump_m, ge=0.0)
    area_radius_m: float = Field(default=PeerLimits.area_radius_m, gt=0.0)

    @property
    def limits(self) -> PeerLimits:
        """The plausibility bounds."""
        return PeerLimits(self.max_peer_speed_mps, self.max_peer_jump_m, self.area_radius_m)


class BoatConfig(_Model):
    """Everything specific to one vehicle."""

    driver: DriverConfig = DriverConfig()
    safety: SafetyConfig = SafetyConfig()
    link: LinkCheckConfig = LinkCheckConfig()

    @model_validator(mode="after")
    def _gps_stream(self) -> BoatConfig:
        hz = self.driver.stream_rates_hz.get("GPS_RAW_INT", 0.0)
        if not hz * self.safety.gps_loss_s > 1.0:
            raise ValueError(
                "driver.stream_rates_hz.GPS_RAW_INT must be faster than 1 / safety.gps_loss_s "
                "(GPS loss is judged on the age of the last GPS_RAW_INT)"
            )
        return self


def parse_boat_config(data: dict[str, Any]) -> BoatConfig:
    """Validate a parsed boat configuration.

    Raises:
        ConfigError: naming the first invalid field.
    """
    strict_numbers(data, BoatConfig, "")  # true or "5" is not a number, 7.0 not an id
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
        ConfigError: on ``--config``: not a regular UTF-8 file of at most
            :data:`~hqp_caging.app.scenario.MAX_FILE_BYTES`, or invalid TOML;
            else naming the first invalid field.
    """
    if path is None:
        return BoatConfig()
    # the scenario file's reader: a regular UTF-8 file of bounded size (a FIFO
    # blocked the read for good, a binary file or deep nesting raised past it)
    return parse_boat_config(load_toml(path, "--config"))
