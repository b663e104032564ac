"""Scenario files: TOML schema, validation and the built-in Echo Park Lake scenario.

A scenario places the two boats, the target and the goal, and sets the
environment, the controller and the link. Positions are in the local frame
(``x`` east, ``y`` north, metres from ``[origin]``) or geographic
(``lat``, ``lon`` in degrees, as the paper passed GPS coordinates to the
boats). Headings are compass headings: degrees clockwise from north.
Velocities (``current``, ``wind``) are ``[east, north]`` in m/s.

```toml
[origin]      lat = 34.0728, lon = -118.2608     # optional; default Echo Park Lake
[port]        x = -5.0, y = 0.0, heading_deg = 0.0
[starboard]   x = 5.0,  y = 0.0, heading_deg = 0.0
[target]      x = 10.0, y = 40.0                 # or lat = ..., lon = ...
[goal]        x = 45.0, y = 60.0
[environment] current = [0.05, 0.02]  wind = [1.5, -1.0]
[controller]  kind = "hqp", solver = "daqp-hier"
[guidance]    mode = "planned", turning_radius_m = 20.0   # optional; default "point"
[[obstacles]] x = 20.0, y = 55.0, radius_m = 3.0          # optional, any number
[boundary]    vertices = [[-40, -20], [90, -20], [90, 120], [-40, 120]]   # optional
```

With obstacles, a boundary or planned guidance, the scenario is also checked
for flyability at load time: no obstacle on the goal, the target or a start,
the boundary containing the starts, the target and the goal, and a first
approach and transport path planned (:mod:`hqp_caging.mission.supervisor.guided`).

Every table and key is validated: a missing key, a wrong type, NaN or inf,
an unknown key, vessels on top of each other or an unknown solver raise
:class:`~hqp_caging.errors.ConfigError` whose field is the dotted path
(``port.x``), so the command line can print one line and exit with status 2.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from hqp_caging.errors import ConfigError, GuidanceError
from hqp_caging.guidance import Boundary, Circle, GuidanceConfig, formation_pose
from hqp_caging.guidance import Pose as PathPose
from hqp_caging.interfaces.geodesy import ECHO_PARK_LAKE, GeoOrigin
from hqp_caging.interfaces.rope_line import ROPE_LINE
from hqp_caging.mission.config import GainConfig, SupervisorConfig, SupervisorTuning
from hqp_caging.mission.supervisor.setup import GuidanceMode, GuidanceSetup

__all__ = [
    "BoundarySection",
    "ControllerConfig",
    "EnvironmentConfig",
    "GuidanceSection",
    "LinkConfig",
    "MissionConfig",
    "ObstacleSection",
    "Point",
    "Pose",
    "RopeSection",
    "Scenario",
    "SensorConfig",
    "SupervisorConfig",
    "default_scenario",
    "guidance_setup",
    "load_scenario",
    "parse_scenario",
]

#: Vessels closer than this at the start are "on top of each other" [m].
MIN_START_SEPARATION = 2.0


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class Point(_Model):
    """A position: local (x, y) [m] or geographic (lat, lon) [deg], not both."""

    x: float | None = None
    y: float | None = None
    lat: float | None = Field(default=None, ge=-90.0, le=90.0)
    lon: float | None = Field(default=None, ge=-180.0, le=180.0)

    @model_validator(mode="after")
    def _one_form(self) -> Point:
        given_local = (self.x is not None, self.y is not None)
        given_geo = (self.lat is not None, self.lon is not None)
        if not (
            given_local in ((True, True), (False, False))
            and given_geo in ((True, True), (False, False))
            and any(given_local) != any(given_geo)
        ):
            raise ValueError("give either x and y [m] or lat and lon [deg]")
        return self

    def local(self, origin: GeoOrigin) -> tuple[float, float]:
        """The point in the local frame [m]."""
        if self.x is not None and self.y is not None:
            return (self.x, self.y)
        if self.lat is None or self.lon is None:  # excluded by the validator
            raise ConfigError("point", self, "needs x and y or lat and lon")
        return origin.to_local(self.lat, self.lon)


class Pose(Point):
    """A vessel's start: position and compass heading [deg, clockwise from north]."""

    heading_deg: float = 0.0


class Target(Point):
    """The floating object: initial position, body and (for an active target) its reports.

    Attributes:
        radius_m: object radius [m].
        mass_kg: object mass [kg].
        active: the object broadcasts its own noisy GPS position (else the vessels
            only know its initial position).
        report_rate_hz: report rate of an active target [Hz].
        noise_m: white position noise of the reports, per axis [m].
        latency_s: delay of the reports [s].
    """

    radius_m: float = Field(default=0.4, gt=0.0)
    mass_kg: float = Field(default=10.0, gt=0.0)
    active: bool = True
    report_rate_hz: float = Field(default=1.0, gt=0.0)
    noise_m: float = Field(default=1.0, ge=0.0)
    latency_s: float = Field(default=0.3, ge=0.0)


class Goal(Point):
    """The designated position and the delivery radius [m]."""

    radius_m: float = Field(default=3.0, gt=0.0)


class EnvironmentConfig(_Model):
    """Water current and wind (ENU, m/s), both seeded."""

    current: tuple[float, float] = (0.05, 0.02)
    wind: tuple[float, float] = (1.5, -1.0)
    current_variation: float = Field(default=0.02, ge=0.0)
    wind_gust_std: float = Field(default=0.5, ge=0.0)


class ControllerConfig(_Model):
    """Task merger: ``kind`` nsb | hqp, HQP ``solver`` backend name, speed bound."""

    kind: Literal["nsb", "hqp"] = "hqp"
    solver: str = "daqp-hier"
    v_max: float = Field(default=1.5, gt=0.0)
    polygon_sides: int = Field(default=16, ge=3)
    speed_model: Literal["polygon", "cone"] = "polygon"


class LinkConfig(_Model):
    """Boat-to-boat radio link: message rate [Hz], latency and jitter [s], loss [0, 1)."""

    rate_hz: float = Field(default=2.0, gt=0.0)
    latency_s: float = Field(default=0.1, ge=0.0)
    jitter_s: float = Field(default=0.05, ge=0.0)
    loss: float = Field(default=0.0, ge=0.0, lt=1.0)
    silence_after_s: float | None = Field(default=None, ge=0.0)
    silent_vessel: Literal["port", "starboard"] = "starboard"


class SensorConfig(_Model):
    """Sensor noise and timing (rates follow the paper's Figure 7)."""

    gps_noise_m: float = Field(default=0.5, ge=0.0)
    gps_latency_s: float = Field(default=0.1, ge=0.0)
    gps_dropout: float = Field(default=0.0, ge=0.0, lt=1.0)
    compass_noise_deg: float = Field(default=2.0, ge=0.0)


class RopeSection(_Model):
    """The floating rope between the sterns (see :class:`hqp_caging.sim.rope.RopeConfig`).

    ``enabled = false`` runs the paper's rehearsal without rope and object:
    success is then the barycenter delivered.
    """

    enabled: bool = True
    length_m: float = Field(default=ROPE_LINE.length_m, gt=0.0)
    segments: int = Field(default=ROPE_LINE.segments, ge=2)
    diameter_m: float = Field(default=ROPE_LINE.diameter_m, gt=0.0)
    mass_per_length_kg_m: float = Field(default=ROPE_LINE.mass_per_length_kg_m, gt=0.0)
    axial_stiffness_n: float = Field(default=ROPE_LINE.axial_stiffness_n, gt=0.0)
    feedforward: bool = True


class MissionConfig(_Model):
    """Run length [s], integrator step [s], layer rates [Hz]."""

    duration_s: float = Field(default=600.0, gt=0.0)
    dt: float = Field(default=0.1, gt=0.0, le=0.1)
    merger_rate_hz: float = Field(default=1.0, gt=0.0)
    control_rate_hz: float = Field(default=10.0, gt=0.0)
    stop_speed_mps: float = Field(default=0.15, ge=0.0)


class GuidanceSection(_Model):
    """``[guidance]``: ``mode`` and the :class:`~hqp_caging.guidance.GuidanceConfig` fields.

    ``mode = "point"`` (the default) aims the barycenter at points (the
    target, the goal); ``"planned"`` follows planned flyable paths. The other
    keys of the table are the planner's and follower's parameters.
    """

    mode: GuidanceMode = "point"
    params: GuidanceConfig = GuidanceConfig()

    @model_validator(mode="before")
    @classmethod
    def _split(cls, data: object) -> object:
        """The table's keys other than ``mode`` are the parameters."""
        if isinstance(data, dict) and "params" not in data:
            rest = {k: v for k, v in data.items() if k != "mode"}
            return {"mode": data.get("mode", "point"), "params": rest}
        return data


class ObstacleSection(_Model):
    """One ``[[obstacles]]`` entry: a circle, local centre (x, y) [m] and radius [m]."""

    x: float
    y: float
    radius_m: float = Field(gt=0.0)


class BoundarySection(_Model):
    """``[boundary]``: the polygon the formation stays inside, local (x, y) vertices [m]."""

    vertices: tuple[tuple[float, float], ...] = Field(min_length=3)


class Scenario(_Model):
    """A complete mission scenario (see the module docstring for the TOML form)."""

    name: str = "scenario"
    origin: tuple[float, float] = (ECHO_PARK_LAKE.lat, ECHO_PARK_LAKE.lon)
    port: Pose
    starboard: Pose
    target: Target
    goal: Goal
    environment: EnvironmentConfig = EnvironmentConfig()
    rope: RopeSection = RopeSection()
    controller: ControllerConfig = ControllerConfig()
    gains: GainConfig = GainConfig()
    supervisor: SupervisorConfig = SupervisorConfig()
    link: LinkConfig = LinkConfig()
    sensors: SensorConfig = SensorConfig()
    mission: MissionConfig = MissionConfig()
    guidance: GuidanceSection = GuidanceSection()
    obstacles: tuple[ObstacleSection, ...] = ()
    boundary: BoundarySection | None = None

    @property
    def geo_origin(self) -> GeoOrigin:
        """The origin of the local frame."""
        return GeoOrigin(*self.origin)

    def local(self, point: Point) -> tuple[float, float]:
        """A point of this scenario in the local frame [m]."""
        return point.local(self.geo_origin)

    def without_rope(self) -> Scenario:
        """The same scenario with the rope and object off (the paper's rope-less mission)."""
        return self.model_copy(update={"rope": self.rope.model_copy(update={"enabled": False})})


def _field_of(err: ValidationError) -> tuple[str, str, object]:
    """(dotted field, reason, value) of the first error.

    A :class:`ConfigError` raised while building a nested configuration
    dataclass (``[gains]``, ``[supervisor]``) names the dataclass's field; it
    is prefixed with the table's location: ``supervisor.lost_ticks``.
    """
    first = err.errors()[0]
    loc = ".".join(str(x) for x in first["loc"] if not str(x).startswith("function-"))
    loc = loc.replace("guidance.params", "guidance")
    cause = first.get("ctx", {}).get("error")
    if isinstance(cause, ConfigError):
        if cause.field == loc or cause.field.startswith(loc + "."):
            return cause.field, cause.reason, cause.value
        return ".".join(x for x in (loc, cause.field) if x), cause.reason, cause.value
    msg = str(first["msg"]).removeprefix("Value error, ")
    return loc or "scenario", msg, first.get("input")


def guidance_setup(scn: Scenario) -> GuidanceSetup:
    """The supervisors' guidance for ``scn``: mode, parameters, obstacles, boundary, current.

    Raises:
        ConfigError: a boundary whose edges cross (``boundary.vertices``).
    """
    boundary = None
    if scn.boundary is not None:
        try:
            boundary = Boundary(scn.boundary.vertices)
        except ConfigError as exc:
            raise ConfigError("boundary.vertices", scn.boundary.vertices, exc.reason) from None
    return GuidanceSetup(
        mode=scn.guidance.mode,
        config=scn.guidance.params,
        obstacles=tuple(Circle(o.x, o.y, o.radius_m) for o in scn.obstacles),
        boundary=boundary,
        current=scn.environment.current,
        object_radius_m=scn.target.radius_m,
    )


def _check_guidance(scn: Scenario) -> None:
    """Obstacles and boundary clear of the starts, target and goal; first paths exist.

    Raises:
        ConfigError: naming the obstacle, ``boundary.vertices``, ``target`` (no
            approach path) or ``goal`` (no transport path).
    """
    from hqp_caging.mission.supervisor.guided import plan_approach, plan_transport

    g = guidance_setup(scn)
    places = {
        "port start": (scn.local(scn.port), 0.0),
        "starboard start": (scn.local(scn.starboard), 0.0),
        "target": (scn.local(scn.target), scn.target.radius_m),
        "goal": (scn.local(scn.goal), scn.goal.radius_m),
    }
    for i, ob in enumerate(scn.obstacles):
        for what, (point, radius) in places.items():
            if math.dist(point, (ob.x, ob.y)) < ob.radius_m + radius:
                raise ConfigError(
                    f"obstacles[{i}]", {"x": ob.x, "y": ob.y}, f"obstacle covers the {what}"
                )
    if g.boundary is not None:
        inside = g.boundary.contains(np.array([p for p, _ in places.values()], dtype=float))
        for what, ok in zip(places, inside, strict=True):
            if not ok:
                raise ConfigError("boundary.vertices", scn.boundary, f"does not contain the {what}")
    p = np.array([*scn.local(scn.port), *scn.local(scn.starboard)], dtype=float)
    target, goal = scn.local(scn.target), scn.local(scn.goal)
    try:
        approach = plan_approach(g, formation_pose(p), target, goal)
    except GuidanceError as exc:
        raise ConfigError("target", target, f"no flyable approach path: {exc.reason}") from None
    h = approach.approach_heading
    past = scn.supervisor.overtake_past_m
    start = PathPose(target[0] + past * math.cos(h), target[1] + past * math.sin(h), h)
    depth = SupervisorTuning().steer_depth_rope_fraction * scn.rope.length_m
    try:
        plan_transport(g, start, target, goal, depth if scn.rope.enabled else 0.0)
    except GuidanceError as exc:
        raise ConfigError("goal", goal, f"goal unreachable: {exc.reason}") from None


def _check(scn: Scenario) -> Scenario:
    from hqp_caging.control.hqp.backends import available_backends

    if scn.controller.kind == "hqp" and scn.controller.solver not in available_backends():
        raise ConfigError(
            "controller.solver",
            scn.controller.solver,
            "unknown solver backend; available: " + ", ".join(available_backends()),
        )
    if scn.controller.speed_model == "cone" and scn.controller.solver != "clarabel-cone":
        raise ConfigError("controller.speed_model", "cone", "needs solver = 'clarabel-cone'")
    px, py = scn.local(scn.port)
    sx, sy = scn.local(scn.starboard)
    if math.hypot(sx - px, sy - py) < MIN_START_SEPARATION:
        raise ConfigError(
            "starboard",
            {"x": sx, "y": sy},
            f"vessels on top of each other (closer than {MIN_START_SEPARATION} m to port)",
        )
    if scn.guidance.mode == "planned" or scn.obstacles or scn.boundary is not None:
        _check_guidance(scn)
    return scn


def parse_scenario(data: dict[str, Any], name: str = "scenario") -> Scenario:
    """Validate a scenario given as nested dictionaries (the parsed TOML).

    Raises:
        ConfigError: naming the first invalid field.
    """
    raw = dict(data)
    origin = raw.pop("origin", None)
    if origin is not None:
        if not isinstance(origin, dict) or set(origin) != {"lat", "lon"}:
            raise ConfigError("origin", origin, "needs exactly lat and lon [deg]")
        raw["origin"] = (origin["lat"], origin["lon"])
    raw.setdefault("name", name)
    try:
        scn = Scenario.model_validate(raw)
    except ValidationError as exc:
        field, msg, value = _field_of(exc)
        raise ConfigError(field, value, msg) from None
    return _check(scn)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Raises:
        ConfigError: unreadable file, invalid TOML or an invalid field.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError("scenario", str(p), f"cannot read file: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("scenario", str(p), f"invalid TOML: {exc}") from None
    return parse_scenario(data, name=p.stem)


def default_scenario() -> Scenario:
    """The built-in Echo Park Lake scenario (paper section VI, Figures 8-11).

    The boats start 10 m apart heading north; the target is 40 m ahead and
    slightly east, so that the approach lasts about 40 s with the paper's
    gains, and the goal lies 40 m further north-east, so the formation turns
    before the transport. A light current (0.05 m/s) and wind (1.8 m/s) make
    the boats drift, as in the paper's video.
    """
    return parse_scenario(
        {
            "port": {"x": -5.0, "y": 0.0, "heading_deg": 0.0},
            "starboard": {"x": 5.0, "y": 0.0, "heading_deg": 0.0},
            "target": {"x": 8.0, "y": 40.0},
            "goal": {"x": 40.0, "y": 75.0},
        },
        name="echo-park-lake",
    )
