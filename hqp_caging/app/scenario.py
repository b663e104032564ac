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
[guidance]    mode = "planned", turning_radius_m = 20.0   # optional; default "planned"
[[obstacles]] x = 20.0, y = 55.0, radius_m = 3.0          # optional, any number
[boundary]    vertices = [[-40, -20], [90, -20], [90, 120], [-40, 120]]   # optional
```

With obstacles, a boundary or planned guidance, the scenario is also checked
for flyability at load time: no obstacle on the goal, the target or a start,
the boundary containing the starts, the target and the goal, and a first
approach and transport path planned (:mod:`hqp_caging.mission.supervisor.guided`).

Validation happens before anything runs, in three passes, and every failure
raises :class:`~hqp_caging.errors.ConfigError` whose field is the dotted path
(``port.x``), so the command line prints one line and exits with status 2:

1. the file: a regular UTF-8 file without a byte-order mark, at most
   :data:`MAX_FILE_BYTES`, valid TOML;
2. each field: its type (numbers are numbers: ``true`` or ``"5"`` is not a
   number, ``20.0`` is not an integer), finite, within its range; unknown
   keys are refused;
3. the mission as a whole: ranges that follow from the hull
   (:func:`hqp_caging.interfaces.hull.qboat_params`), the rope, the
   simulator's clock and the low-level loop (see :func:`check_scenario` and
   ``docs/scenario.md`` for each bound and its origin).

Values that are possible but unusual (a current the boats make little way
against, a mission too short to reach the goal...) pass and are reported by
:func:`scenario_warnings`, one line each.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    StrictFloat,
    StrictInt,
    StrictStr,
    ValidationError,
    field_validator,
    model_validator,
)

from hqp_caging.control.hqp.speed import SpeedBound, SpeedModel
from hqp_caging.control.merger import DEFAULT_BACKEND
from hqp_caging.errors import ConfigError, GuidanceError, SearchBudgetError, UnknownBackendError
from hqp_caging.guidance import (
    Boundary,
    Circle,
    GuidanceConfig,
    formation_pose,
    search_budget_scope,
)
from hqp_caging.guidance import Pose as PathPose
from hqp_caging.guidance.obstacles import connected
from hqp_caging.guidance.planner import heading_candidates
from hqp_caging.interfaces.geodesy import ECHO_PARK_LAKE, WGS84_SEMI_MAJOR_M, GeoOrigin
from hqp_caging.interfaces.hull import STERN_ATTACHMENT, HullFigures, qboat_params
from hqp_caging.interfaces.rope_line import ROPE_LINE
from hqp_caging.mission.config import GainConfig, SupervisorConfig, SupervisorTuning
from hqp_caging.mission.supervisor.setup import GuidanceMode, GuidanceSetup

if typing.TYPE_CHECKING:
    from hqp_caging.sim.rope import RopeConfig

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
    "ScenarioWarning",
    "SensorConfig",
    "SupervisorConfig",
    "check_scenario",
    "default_scenario",
    "drift_speed_made_good",
    "guidance_setup",
    "head_wind_speed",
    "load_scenario",
    "load_toml",
    "parse_scenario",
    "read_scenario_text",
    "scenario_warnings",
    "strict_numbers",
]

_HULL = qboat_params()
_WATER = HullFigures()

#: The hull's top speed through calm water at full forward thrust [m/s]
#: (:class:`~hqp_caging.interfaces.hull.VesselParams`): the most any speed
#: limit can ask of it.
TOP_SPEED_MPS = _HULL.top_speed
#: Full forward thrust of one hull, both thrusters [N].
FULL_THRUST_N = 2.0 * _HULL.thrust_forward
#: Hull length [m]. A hull's contact capsule reaches L/2 from its centre, so two
#: hull centres less than L apart may overlap, and an object closer than
#: L/2 + its radius to a hull centre may be inside the hull.
HULL_LENGTH_M = _HULL.length
#: Range of the local frame [m]: the distance from the origin at which the
#: tangent plane departs from the ellipsoid by one hull length
#: (d^2 / (2 R) = L). Every position, noise and length must fit in it.
LOCAL_RANGE_M = float(math.floor(math.sqrt(2.0 * WGS84_SEMI_MAJOR_M * HULL_LENGTH_M)))
#: Largest origin latitude [deg]: the local frame (east-west radius
#: R cos(lat), zero at a pole) must not reach a pole.
MAX_ORIGIN_LAT_DEG = 90.0 - math.degrees(LOCAL_RANGE_M / WGS84_SEMI_MAJOR_M)
#: Headings are compass angles: at most one turn either way [deg].
MAX_HEADING_DEG = 360.0
#: A compass error beyond half a turn means nothing [deg].
MAX_COMPASS_NOISE_DEG = 180.0
#: Sides of the speed polygon: each side is one inequality row of every merge;
#: the inscribed 64-gon is within 1 - cos(pi / 64) = 0.12 % of the speed disc.
MAX_POLYGON_SIDES = 64
#: Simulator clock resolution [ticks/s]: as :data:`hqp_caging.sim.scheduler.TICKS_PER_SECOND`
#: (the scheduler counts time in whole microseconds; a test keeps the two equal).
TICKS_PER_SECOND = 1_000_000
#: Rate of the mission runner's fixed receive layers (link and target reports) [Hz]:
#: boundary layers, so the dynamics step must divide their period.
RECEIVE_RATE_HZ = 10.0
#: Work bound: dynamics steps of one mission (``duration_s / dt``); the default
#: mission is 6000.
MAX_STEPS = 1_000_000
#: Work bound: rope segments (the rope's step is linear in them; default 20).
MAX_ROPE_SEGMENTS = 200
#: Largest scenario file [bytes] (a scenario is a few hundred bytes).
MAX_FILE_BYTES = 1 << 20
#: Most extreme variation of current and wind counted as sustained: mean speed
#: plus this many standard deviations of the variation.
DRIFT_SIGMAS = 3.0
#: Square root of the float64 machine epsilon: the smallest share of a sum a
#: term may have and keep half its digits.
_SQRT_EPS = math.sqrt(float(np.finfo(np.float64).eps))
#: Median of the half-normal link jitter |N(0, sigma)|, in units of sigma.
_HALF_NORMAL_MEDIAN = 0.6744897501960817


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


# Numbers are strict: an int or a float, never a boolean or a string
# (pydantic's StrictFloat takes ints, StrictInt refuses floats).
Real = StrictFloat
Count = StrictInt
Flag = StrictBool


class Point(_Model):
    """A position: local (x, y) [m] or geographic (lat, lon) [deg], not both.

    The point must lie within :data:`LOCAL_RANGE_M` of the origin (checked by
    :func:`check_scenario`, which converts geographic points first).
    """

    x: Real | None = None
    y: Real | None = None
    lat: Real | None = Field(default=None, ge=-90.0, le=90.0)
    lon: Real | None = Field(default=None, ge=-180.0, le=180.0)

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

    heading_deg: Real = Field(default=0.0, ge=-MAX_HEADING_DEG, le=MAX_HEADING_DEG)


class Target(Point):
    """The floating object: initial position, body and (for an active target) its reports.

    Attributes:
        radius_m: object radius [m]; with the rope, at least the rope's
            diameter and a circumference shorter than the rope.
        mass_kg: object mass [kg]; with the rope, the object floats no deeper
            (m / (rho_w pi r^2)) than its diameter.
        active: the object broadcasts its own noisy GPS position (else the vessels
            only know its initial position).
        report_rate_hz: report rate of an active target [Hz], at most one per
            dynamics step.
        noise_m: white position noise of the reports, per axis [m].
        latency_s: delay of the reports [s], shorter than the mission.
    """

    radius_m: Real = Field(default=0.4, gt=0.0)
    mass_kg: Real = Field(default=10.0, gt=0.0)
    active: Flag = True
    report_rate_hz: Real = Field(default=1.0, gt=0.0)
    noise_m: Real = Field(default=1.0, ge=0.0, le=LOCAL_RANGE_M)
    latency_s: Real = Field(default=0.3, ge=0.0)


class Goal(Point):
    """The designated position and the delivery radius [m]."""

    radius_m: Real = Field(default=3.0, gt=0.0, le=LOCAL_RANGE_M)


class EnvironmentConfig(_Model):
    """Water current and wind (ENU, m/s), both seeded.

    The boats must be able to make way against the current and a head wind at
    their worst (see :func:`drift_speed_made_good`).
    """

    current: tuple[Real, Real] = (0.05, 0.02)
    wind: tuple[Real, Real] = (1.5, -1.0)
    current_variation: Real = Field(default=0.02, ge=0.0)
    wind_gust_std: Real = Field(default=0.5, ge=0.0)


class ControllerConfig(_Model):
    """Task merger: ``kind`` nsb | hqp, HQP ``solver`` backend name, speed bound.

    ``v_max`` [m/s] is at most the hull's top speed (:data:`TOP_SPEED_MPS`) and
    above ``mission.stop_speed_mps``; ``polygon_sides`` is 3 to
    :data:`MAX_POLYGON_SIDES`. ``solver`` must be an installed backend whatever
    ``kind`` is (``--controller hqp`` may select it).
    """

    kind: Literal["nsb", "hqp"] = "hqp"
    solver: StrictStr = DEFAULT_BACKEND
    v_max: Real = Field(default=1.5, gt=0.0, le=TOP_SPEED_MPS)
    polygon_sides: Count = Field(default=SpeedBound.polygon_sides, ge=3, le=MAX_POLYGON_SIDES)
    speed_model: SpeedModel = SpeedBound.speed_model


class LinkConfig(_Model):
    """Boat-to-boat radio link: message rate [Hz], latency and jitter [s], loss [0, 1).

    Most messages must arrive before the peer timeout
    (``supervisor.peer_timeout_s``), and at least one be sent within it.
    """

    rate_hz: Real = Field(default=2.0, gt=0.0)
    latency_s: Real = Field(default=0.1, ge=0.0)
    jitter_s: Real = Field(default=0.05, ge=0.0)
    loss: Real = Field(default=0.0, ge=0.0, lt=1.0)
    silence_after_s: Real | None = Field(default=None, ge=0.0)
    silent_vessel: Literal["port", "starboard"] = "starboard"


class SensorConfig(_Model):
    """Sensor noise and timing (rates follow the paper's Figure 7)."""

    gps_noise_m: Real = Field(default=0.5, ge=0.0, le=LOCAL_RANGE_M)
    gps_latency_s: Real = Field(default=0.1, ge=0.0)
    gps_dropout: Real = Field(default=0.0, ge=0.0, lt=1.0)
    compass_noise_deg: Real = Field(default=2.0, ge=0.0, le=MAX_COMPASS_NOISE_DEG)


class RopeSection(_Model):
    """The floating rope between the sterns (see :class:`hqp_caging.sim.rope.RopeConfig`).

    ``enabled = false`` runs the paper's rehearsal without rope and object:
    success is then the barycenter delivered. With the rope, the start gap
    between the sterns must not exceed ``length_m``, the rope must float, its
    segments must be longer than it is thick, and its stiffness must keep the
    hull coupling stable at the dynamics step (see :func:`check_scenario`).
    """

    enabled: Flag = True
    length_m: Real = Field(default=ROPE_LINE.length_m, gt=0.0, le=LOCAL_RANGE_M)
    segments: Count = Field(default=ROPE_LINE.segments, ge=2, le=MAX_ROPE_SEGMENTS)
    diameter_m: Real = Field(default=ROPE_LINE.diameter_m, gt=0.0)
    mass_per_length_kg_m: Real = Field(default=ROPE_LINE.mass_per_length_kg_m, gt=0.0)
    axial_stiffness_n: Real = Field(default=ROPE_LINE.axial_stiffness_n, gt=0.0)
    feedforward: Flag = True

    def sim_config(self) -> RopeConfig:
        """The simulator's rope of this section (:class:`hqp_caging.sim.rope.RopeConfig`)."""
        from hqp_caging.sim.rope import RopeConfig

        return RopeConfig(
            length=self.length_m,
            segments=self.segments,
            diameter=self.diameter_m,
            mass_per_length=self.mass_per_length_kg_m,
            axial_stiffness=self.axial_stiffness_n,
        )


class MissionConfig(_Model):
    """Run length [s], integrator step [s], layer rates [Hz].

    ``dt`` is a whole number of microseconds (the simulator's clock), so at
    least 1 us, that divides the period of every layer that acts on the boats
    (merger, control, link, the 10 Hz receive layers), so at most 0.1 s;
    ``duration_s / dt`` is at most :data:`MAX_STEPS`, and no layer's period
    is longer than that.
    """

    duration_s: Real = Field(default=600.0, gt=0.0)
    dt: Real = Field(default=0.1, ge=1.0 / TICKS_PER_SECOND, le=1.0 / RECEIVE_RATE_HZ)
    merger_rate_hz: Real = Field(default=1.0, gt=0.0)
    control_rate_hz: Real = Field(default=10.0, gt=0.0)
    stop_speed_mps: Real = Field(default=0.15, ge=0.0)


def _check_name(value: str) -> str:
    if not value or len(value) > 128:
        raise ValueError("must be 1 to 128 characters")
    if value in (".", "..") or any(c in value for c in "/\\") or not value.isprintable():
        raise ValueError(
            "must be a plain name (no path separator, no control character, not '.' or '..'):"
            " it names the run's output directory"
        )
    return value


class GuidanceSection(_Model):
    """``[guidance]``: ``mode`` and the :class:`~hqp_caging.guidance.GuidanceConfig` fields.

    ``mode = "planned"`` (the default) follows planned flyable paths;
    ``"point"`` aims the barycenter at points (the target, the goal: the
    paper's guidance, as published). The other keys of the table are the
    planner's and follower's parameters.
    """

    #: The table's keys other than ``mode`` are this field's (see :func:`strict_numbers`).
    FLATTENED: typing.ClassVar[str] = "params"

    mode: GuidanceMode = "planned"
    params: GuidanceConfig = GuidanceConfig()

    @model_validator(mode="before")
    @classmethod
    def _split(cls, data: object) -> object:
        """The table's keys other than ``mode`` are the parameters."""
        if isinstance(data, dict) and "params" not in data:
            rest = {k: v for k, v in data.items() if k != "mode"}
            return {"mode": data.get("mode", "planned"), "params": rest}
        return data


class ObstacleSection(_Model):
    """One ``[[obstacles]]`` entry: a circle, local centre (x, y) [m] and radius [m]."""

    x: Real = Field(ge=-LOCAL_RANGE_M, le=LOCAL_RANGE_M)
    y: Real = Field(ge=-LOCAL_RANGE_M, le=LOCAL_RANGE_M)
    radius_m: Real = Field(gt=0.0, le=LOCAL_RANGE_M)


class BoundarySection(_Model):
    """``[boundary]``: the polygon the formation stays inside, local (x, y) vertices [m]."""

    vertices: tuple[tuple[float, float], ...] = Field(min_length=3)


class Scenario(_Model):
    """A complete mission scenario (see the module docstring for the TOML form).

    ``name`` names the default output directory, so it is one plain path
    component.
    """

    name: StrictStr = "scenario"
    origin: tuple[Real, Real] = (ECHO_PARK_LAKE.lat, ECHO_PARK_LAKE.lon)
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

    @field_validator("name")
    @classmethod
    def _plain_name(cls, value: str) -> str:
        return _check_name(value)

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


@dataclass(frozen=True)
class ScenarioWarning:
    """A value that is possible but unusual: the mission runs, probably not as hoped.

    Attributes:
        field: dotted name of the field, e.g. ``"environment.current"``.
        message: what to expect.
    """

    field: str
    message: str

    def __str__(self) -> str:
        return f"{self.field}: {self.message}"


# ---------------------------------------------------------------- type pass


def _unwrap(tp: Any) -> Any:
    while typing.get_origin(tp) is typing.Annotated:
        tp = typing.get_args(tp)[0]
    return tp


def _schema_fields(tp: Any) -> dict[str, Any] | None:
    """Field annotations of a pydantic model or a dataclass (None for anything else)."""
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return {k: f.annotation for k, f in tp.model_fields.items()}
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return typing.get_type_hints(tp)
    return None


def _number_kind(tp: Any) -> type | None:
    """``float`` or ``int`` for a numeric annotation (optionally ``| None``), else None."""
    tp = _unwrap(tp)
    if tp in (float, int):
        return typing.cast(type, tp)
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        kinds = {_unwrap(a) for a in typing.get_args(tp)} - {type(None)}
        if len(kinds) == 1:
            (only,) = kinds
            return only if only in (float, int) else None
    return None


def strict_numbers(value: object, tp: Any, path: str) -> None:
    """Refuse a boolean or a string for a number, a float for an int, a non-boolean flag.

    Applied to the raw input before the field validation, so that every table
    (``[gains]`` and ``[supervisor]`` included, whatever class validates them)
    treats ``true`` and ``"5"`` as what they are, not as 1 and 5. Descends
    into tables (pydantic models, dataclasses, ``dict`` values) and arrays.

    Raises:
        ConfigError: naming the dotted ``path`` of the offending value.
    """
    fields = _schema_fields(_unwrap(tp))
    if fields is not None:
        if isinstance(value, dict):
            # a table whose keys are another field's (``[guidance]``: its parameters)
            flat = getattr(_unwrap(tp), "FLATTENED", None)
            for key, item in value.items():
                if key in fields:
                    strict_numbers(item, fields[key], f"{path}.{key}" if path else str(key))
                elif flat in fields:
                    strict_numbers({key: item}, fields[flat], path)
        return
    inner = _unwrap(tp)
    if typing.get_origin(inner) is dict and isinstance(value, dict):
        item_type = typing.get_args(inner)[1]
        for key, item in value.items():
            strict_numbers(item, item_type, f"{path}.{key}")
        return
    if typing.get_origin(inner) is tuple and isinstance(value, list):
        args = typing.get_args(inner)
        if len(args) == 2 and args[1] is Ellipsis:
            args = (args[0],) * len(value)
        for k, (item, arg) in enumerate(zip(value, args, strict=False)):
            strict_numbers(item, arg, f"{path}.{k}")
        return
    if inner is bool and value is not None and not isinstance(value, bool):
        raise ConfigError(path, value, "must be true or false")
    kind = _number_kind(tp)
    if kind is None or value is None:
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(path, value, f"must be a number, not {type(value).__name__}")
    if kind is int and not isinstance(value, int):
        raise ConfigError(path, value, "must be an integer")


# ---------------------------------------------------------------- physics


def head_wind_speed(wind_mps: float) -> float:
    """The hull's top speed through the water against a head wind of ``wind_mps`` [m/s].

    Full forward thrust balances the calm-water surge drag
    (X_u + X_|u|u u) u plus the frontal wind drag 1/2 rho_a c_x A_F (u + W)^2
    (:class:`~hqp_caging.interfaces.hull.VesselParams`); 0 when the wind alone
    outpulls the thrusters at rest.
    """
    k = 0.5 * _HULL.rho_air * _HULL.wind_cx * _HULL.wind_frontal_area
    a = _HULL.surge_quadratic + k
    b = _HULL.surge_linear + 2.0 * k * wind_mps
    c = k * wind_mps * wind_mps - FULL_THRUST_N
    if c >= 0.0:
        return 0.0
    return (-b + math.sqrt(b * b - 4.0 * a * c)) / (2.0 * a)


def drift_speed_made_good(env: EnvironmentConfig) -> float:
    """Worst-case speed a hull makes good over ground against current and wind [m/s].

    The current and the wind at their worst sustained strength (mean speed
    plus :data:`DRIFT_SIGMAS` standard deviations of their variation) both
    against the boat: its top speed through the water in that head wind
    (:func:`head_wind_speed`) minus the current. Zero or less: the boats
    cannot make way against them, the mission is infeasible.
    """
    current = math.hypot(*env.current) + DRIFT_SIGMAS * env.current_variation
    wind = math.hypot(*env.wind) + DRIFT_SIGMAS * env.wind_gust_std
    return head_wind_speed(wind) - current


def _stern(pose: Pose, xy: tuple[float, float]) -> tuple[float, float]:
    """World position of a hull's stern fitting (:data:`STERN_ATTACHMENT`) [m].

    The compass heading is turned into an ENU yaw as
    :func:`hqp_caging.interfaces.geometry.compass_deg_to_yaw` does (inline: that
    module loads numpy, which validation does not need).
    """
    yaw = math.radians(90.0 - pose.heading_deg)
    bx, by = STERN_ATTACHMENT
    return (
        xy[0] + bx * math.cos(yaw) - by * math.sin(yaw),
        xy[1] + bx * math.sin(yaw) + by * math.cos(yaw),
    )


def _given(table: object, name: str) -> bool:
    """Whether the scenario set ``table.name``.

    A pydantic model knows its fields set; for another class (a dataclass), a
    value different from the class default counts as set.
    """
    fields_set = getattr(table, "model_fields_set", None)
    if isinstance(fields_set, set):
        return name in fields_set
    try:
        default = getattr(type(table)(), name)
    except (TypeError, ValueError):
        return True
    return bool(getattr(table, name) != default)


def _draft(target: Target) -> float:
    """Flotation draft of the object, m / (rho_w pi r^2) [m]."""
    return target.mass_kg / (_WATER.rho_water * math.pi * target.radius_m**2)


def _period_ticks(rate_hz: float) -> int:
    """A layer's period as the scheduler rounds it [us]."""
    return round(TICKS_PER_SECOND / rate_hz)


def _coordinate_field(name: str, point: Point, xy: tuple[float, float]) -> str:
    big_x = abs(xy[0]) >= abs(xy[1])
    if point.x is not None:
        return f"{name}.x" if big_x else f"{name}.y"
    return f"{name}.lon" if big_x else f"{name}.lat"


def _check_geometry(scn: Scenario) -> None:
    points: dict[str, tuple[Point, tuple[float, float]]] = {}
    for name in ("port", "starboard", "target", "goal"):
        point: Point = getattr(scn, name)
        xy = scn.local(point)
        if not math.hypot(*xy) <= LOCAL_RANGE_M:
            raise ConfigError(
                _coordinate_field(name, point, xy),
                {"x": xy[0], "y": xy[1]},
                f"farther than {LOCAL_RANGE_M:.0f} m from the origin, the range of the local "
                "frame (the tangent plane is one hull length off the ellipsoid there)",
            )
        points[name] = (point, xy)
    port, stbd = points["port"][1], points["starboard"][1]
    if math.dist(port, stbd) < HULL_LENGTH_M:
        raise ConfigError(
            "starboard",
            {"x": stbd[0], "y": stbd[1]},
            f"vessels on top of each other (closer than one hull length, {HULL_LENGTH_M} m, "
            "to port)",
        )
    target, goal = points["target"][1], points["goal"][1]
    reach = 0.5 * HULL_LENGTH_M + scn.target.radius_m
    for role, xy in (("port", port), ("starboard", stbd)):
        if math.dist(target, xy) < reach:
            raise ConfigError(
                "target",
                {"x": target[0], "y": target[1]},
                f"on the {role} vessel (closer than half a hull length plus the object's "
                f"radius, {reach:.2f} m)",
            )
    if math.dist(target, goal) <= scn.goal.radius_m:
        raise ConfigError(
            "goal",
            {"x": goal[0], "y": goal[1]},
            f"the target starts inside the goal radius ({scn.goal.radius_m} m): nothing to deliver",
        )
    if scn.rope.enabled:
        rope = scn.rope
        gap = math.dist(_stern(scn.port, port), _stern(scn.starboard, stbd))
        if gap > rope.length_m:
            raise ConfigError(
                "starboard",
                {"x": stbd[0], "y": stbd[1]},
                f"the sterns start {gap:.2f} m apart, more than the rope's length "
                f"({rope.length_m} m, rope.length_m)",
            )
        tg = scn.target
        if tg.radius_m < rope.diameter_m:
            raise ConfigError(
                "target.radius_m",
                tg.radius_m,
                f"smaller than the rope is thick ({rope.diameter_m} m, rope.diameter_m): "
                "the rope cannot cage it",
            )
        draft = _draft(tg)
        if not draft <= 2.0 * tg.radius_m:
            raise ConfigError(
                "target.mass_kg",
                tg.mass_kg,
                f"the object would float {draft:.3g} m deep, deeper than its diameter "
                f"({2.0 * tg.radius_m:g} m): not a floating disc (at most "
                f"{_WATER.rho_water * math.pi * 2.0 * tg.radius_m**3:.4g} kg at this radius)",
            )
        if 2.0 * math.pi * scn.target.radius_m >= rope.length_m:
            raise ConfigError(
                "target.radius_m",
                scn.target.radius_m,
                f"the rope ({rope.length_m} m) is shorter than the object's circumference: "
                "it cannot go around it",
            )


def _check_rope(scn: Scenario) -> None:
    rope = scn.rope
    if not rope.enabled:
        return
    bound = scn.supervisor.distance_bound_m
    if bound >= rope.length_m:
        given = "length_m" in rope.model_fields_set
        raise ConfigError(
            "rope.length_m" if given else "supervisor.distance_bound_m",
            rope.length_m if given else bound,
            f"the distance task keeps the hulls up to {bound} m apart "
            f"(supervisor.distance_bound_m): the rope ({rope.length_m} m) must be longer",
        )
    if rope.length_m / rope.segments < rope.diameter_m:
        thick = _given(rope, "diameter_m") and not _given(rope, "segments")
        raise ConfigError(
            "rope.diameter_m" if thick else "rope.segments",
            rope.diameter_m if thick else rope.segments,
            f"segments of {rope.length_m / rope.segments:.4g} m are shorter than the rope is "
            f"thick ({rope.diameter_m} m)",
        )
    floats = _WATER.rho_water * math.pi * rope.diameter_m**2 / 4.0
    if rope.mass_per_length_kg_m >= floats:
        raise ConfigError(
            "rope.mass_per_length_kg_m",
            rope.mass_per_length_kg_m,
            f"a floating rope of diameter {rope.diameter_m} m weighs less than "
            f"{floats:.4g} kg/m (it would sink)",
        )
    if rope.axial_stiffness_n <= FULL_THRUST_N:
        raise ConfigError(
            "rope.axial_stiffness_n",
            rope.axial_stiffness_n,
            f"must exceed one hull's full thrust ({FULL_THRUST_N:.3g} N): a softer line more "
            "than doubles its length under one boat's pull",
        )
    # The hull-rope predictor coupling is stable while K dt^2 / m < 2, K = EA / L
    # the taut rope's stiffness at the stern, m the hull's surge mass (hqp_caging.sim.rope).
    dt = scn.mission.dt
    stiffest = 2.0 * _HULL.m11 * rope.length_m / (dt * dt)
    if rope.axial_stiffness_n >= stiffest:
        raise ConfigError(
            "rope.axial_stiffness_n",
            rope.axial_stiffness_n,
            f"must be below {stiffest:.4g} N at dt = {dt} s (the rope-hull coupling is stable "
            "while EA / L dt^2 / m < 2)",
        )
    # The implicit step's matrix is M + dt^2 K per node (hqp_caging.sim.rope): a
    # node mass below sqrt(eps) of a segment's dt^2 EA / l0 keeps fewer than half
    # the float64 digits there, and at eps it is lost in rounding (a slack node's
    # pivot is then zero: the step fails at t = 0 as "not positive definite").
    cfg = rope.sim_config()
    spring = dt * dt * rope.axial_stiffness_n / cfg.segment_length
    if not cfg.node_mass >= _SQRT_EPS * spring:
        lightest = rope.mass_per_length_kg_m * _SQRT_EPS * spring / cfg.node_mass
        raise ConfigError(
            "rope.mass_per_length_kg_m",
            rope.mass_per_length_kg_m,
            f"too light for the implicit rope step at dt = {dt} s: its nodes "
            f"({cfg.node_mass:.3g} kg) keep fewer than half their digits against "
            f"dt^2 EA / l0 = {spring:.3g} kg (at {cfg.node_mass / spring:.1e} of it, the step "
            f"fails); at least {lightest:.3g} kg/m",
        )


def _check_clock(scn: Scenario) -> None:
    """The dynamics step, the layer rates and the mission length against the simulator."""
    mc = scn.mission
    ticks = mc.dt * TICKS_PER_SECOND
    if not (ticks >= 1.0 and abs(ticks - round(ticks)) < 1e-6):
        raise ConfigError(
            "mission.dt", mc.dt, "must be a whole number of microseconds (the simulator's clock)"
        )
    dt_ticks = round(ticks)
    layers = (
        ("mission.merger_rate_hz", mc.merger_rate_hz),
        ("mission.control_rate_hz", mc.control_rate_hz),
        ("link.rate_hz", scn.link.rate_hz),
    )
    if _period_ticks(RECEIVE_RATE_HZ) % dt_ticks:
        raise ConfigError(
            "mission.dt",
            mc.dt,
            f"must divide the {1.0 / RECEIVE_RATE_HZ:g} s period of the {RECEIVE_RATE_HZ:g} Hz "
            "link and target receive layers",
        )
    # a rate so low that its period outlasts the longest mission (or overflows
    # the clock: 1 / 5e-324 is inf) is refused before it is rounded to ticks
    for field, rate in (*layers, ("target.report_rate_hz", scn.target.report_rate_hz)):
        if not TICKS_PER_SECOND / rate <= MAX_STEPS * dt_ticks:
            raise ConfigError(
                field,
                rate,
                f"its period is longer than the longest mission ({MAX_STEPS:.0e} dynamics steps "
                f"of mission.dt = {mc.dt} s)",
            )
    for field, rate in layers:
        period = _period_ticks(rate)
        if period < dt_ticks or period % dt_ticks:
            raise ConfigError(
                field,
                rate,
                f"its period must be a whole number of dynamics steps (mission.dt = {mc.dt} s): "
                f"at most {1.0 / mc.dt:g} Hz, e.g. {1.0 / mc.dt:g}, {0.5 / mc.dt:g} or "
                f"{0.1 / mc.dt:g} Hz",
            )
    steps = mc.duration_s / mc.dt
    if steps > MAX_STEPS:
        defaults = MissionConfig.model_fields
        # name whichever of the two is further off its default
        by_dt = defaults["dt"].default / mc.dt >= mc.duration_s / defaults["duration_s"].default
        raise ConfigError(
            "mission.dt" if by_dt else "mission.duration_s",
            mc.dt if by_dt else mc.duration_s,
            f"{mc.duration_s:g} s at dt = {mc.dt:g} s is {steps:.3g} dynamics steps; at most "
            f"{MAX_STEPS:.0e} (shorten the mission or lengthen the step)",
        )
    if scn.target.active and scn.target.report_rate_hz > 1.0 / mc.dt:
        raise ConfigError(
            "target.report_rate_hz",
            scn.target.report_rate_hz,
            f"at most one report per dynamics step ({1.0 / mc.dt:g} Hz at dt = {mc.dt} s)",
        )


def _check_timing(scn: Scenario) -> None:
    """Rates and delays against the mission, the low-level loop and the peer timeout."""
    from hqp_caging.control.lowlevel import LowLevelConfig

    mc, lk = scn.mission, scn.link
    lowlevel = LowLevelConfig()
    merge_period = 1.0 / mc.merger_rate_hz
    if merge_period >= lowlevel.command_timeout:
        raise ConfigError(
            "mission.merger_rate_hz",
            mc.merger_rate_hz,
            f"the low-level loop stops a boat whose command is older than "
            f"{lowlevel.command_timeout:g} s: merge faster than "
            f"{1.0 / lowlevel.command_timeout:.3g} Hz",
        )
    if merge_period > mc.duration_s:
        raise ConfigError(
            "mission.duration_s",
            mc.duration_s,
            f"shorter than one merger period ({merge_period:g} s): nothing would be planned",
        )
    if 1.0 / mc.control_rate_hz > 1.0 / lowlevel.heading_omega:
        raise ConfigError(
            "mission.control_rate_hz",
            mc.control_rate_hz,
            f"the heading loop closes at {lowlevel.heading_omega:g} rad/s: its period must "
            f"not exceed the loop's time constant ({1.0 / lowlevel.heading_omega:g} s)",
        )
    if mc.stop_speed_mps >= scn.controller.v_max:
        raise ConfigError(
            "mission.stop_speed_mps",
            mc.stop_speed_mps,
            f"must be below controller.v_max ({scn.controller.v_max} m/s): every command would "
            "stop the boats",
        )
    timeout = scn.supervisor.peer_timeout_s
    # the supervisor's timeout is named when the file changed it and not the link's value
    by_timeout = _given(scn.supervisor, "peer_timeout_s")
    if 1.0 / lk.rate_hz >= timeout:
        named = by_timeout and not _given(lk, "rate_hz")
        raise ConfigError(
            "supervisor.peer_timeout_s" if named else "link.rate_hz",
            timeout if named else lk.rate_hz,
            f"at least one message (link.rate_hz = {lk.rate_hz} Hz) per peer timeout "
            f"({timeout} s, supervisor.peer_timeout_s)",
        )
    median = lk.latency_s + _HALF_NORMAL_MEDIAN * lk.jitter_s
    if median >= timeout:
        field = "link.latency_s" if lk.latency_s >= timeout or lk.jitter_s == 0 else "link.jitter_s"
        if by_timeout and not _given(lk, field.split(".")[1]):
            field = "supervisor.peer_timeout_s"
        value = {
            "link.latency_s": lk.latency_s,
            "link.jitter_s": lk.jitter_s,
            "supervisor.peer_timeout_s": timeout,
        }[field]
        raise ConfigError(
            field,
            value,
            f"most messages (latency {lk.latency_s} s, jitter {lk.jitter_s} s) would arrive "
            f"after the peer timeout ({timeout} s, supervisor.peer_timeout_s): the vessels "
            "would hold",
        )
    for field, delay in (
        ("sensors.gps_latency_s", scn.sensors.gps_latency_s),
        ("target.latency_s", scn.target.latency_s),
    ):
        if delay >= mc.duration_s:
            raise ConfigError(field, delay, "as long as the mission: nothing would arrive")


def _check_drift(scn: Scenario) -> None:
    env = scn.environment
    if drift_speed_made_good(env) > 0.0:
        return
    # Name the field given in the file whose default would make the mission feasible
    # (else the first one given, else the current).
    names = ("current", "wind", "current_variation", "wind_gust_std")
    given = [n for n in names if n in env.model_fields_set] or ["current"]
    default = EnvironmentConfig()
    culprit = next(
        (
            n
            for n in given
            if drift_speed_made_good(env.model_copy(update={n: getattr(default, n)})) > 0.0
        ),
        given[0],
    )
    raise ConfigError(
        f"environment.{culprit}",
        getattr(env, culprit),
        f"infeasible mission: the boats (top speed {TOP_SPEED_MPS} m/s, "
        f"{FULL_THRUST_N:.3g} N of thrust) cannot make way against this current and wind "
        f"(mean plus {DRIFT_SIGMAS:g} standard deviations)",
    )


def _check_solver(scn: Scenario) -> None:
    from hqp_caging.control.hqp.backends import available_backends, get_spec

    try:
        get_spec(scn.controller.solver)  # lists (and loads) every backend only if unknown
    except UnknownBackendError:
        raise ConfigError(
            "controller.solver",
            scn.controller.solver,
            "unknown solver backend; available: " + ", ".join(available_backends()),
        ) from None
    if scn.controller.speed_model == "cone" and scn.controller.solver != "clarabel-cone":
        raise ConfigError("controller.speed_model", "cone", "needs solver = 'clarabel-cone'")


def guidance_setup(scn: Scenario) -> GuidanceSetup:
    """The supervisors' guidance for ``scn``: mode, parameters, obstacles, boundary, current.

    With the rope, also the object's free drift in the scenario's mean current
    and wind (:func:`~hqp_caging.sim.floating_object.free_drift`), which the
    final leg follows.

    Raises:
        ConfigError: a boundary whose edges cross, that has no area or too
            many vertices (``boundary.vertices``).
    """
    boundary = None
    if scn.boundary is not None:
        try:
            boundary = Boundary(scn.boundary.vertices)
        except ConfigError as exc:
            raise ConfigError("boundary.vertices", exc.value, exc.reason) from None
    from hqp_caging.sim.floating_object import ObjectConfig, free_drift

    env = scn.environment
    current = (float(env.current[0]), float(env.current[1]))
    wind = (float(env.wind[0]), float(env.wind[1]))
    drift = (  # the object's, where there is one to cage
        free_drift(ObjectConfig(radius=scn.target.radius_m, mass=scn.target.mass_kg), current, wind)
        if scn.rope.enabled
        else None
    )
    return GuidanceSetup(
        mode=scn.guidance.mode,
        config=scn.guidance.params,
        obstacles=tuple(Circle(o.x, o.y, o.radius_m) for o in scn.obstacles),
        boundary=boundary,
        current=scn.environment.current,
        object_radius_m=scn.target.radius_m,
        drift=drift,
    )


def _check_guidance(scn: Scenario) -> None:
    """Obstacles and boundary clear of the starts, target and goal; first paths exist.

    Raises:
        ConfigError: naming the obstacle, ``boundary.vertices``, ``target`` (no
            approach path) or ``goal`` (no passage of the formation's clearance
            from the target, or no transport path from the target on any
            heading tried: ``heading_step_rad`` apart all round).
    """
    from hqp_caging.mission.supervisor.guided import plan_approach, plan_transport

    g = guidance_setup(scn)
    port, stbd = scn.local(scn.port), scn.local(scn.starboard)
    places = {
        "port start": (port, 0.0),
        "starboard start": (stbd, 0.0),
        # the planner's start: an obstacle there (between the hulls) blocks every path
        "formation start (midway between the boats)": (
            ((port[0] + stbd[0]) / 2.0, (port[1] + stbd[1]) / 2.0),
            0.0,
        ),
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
    start = formation_pose(p)
    budget = g.config.search_budget
    try:
        with search_budget_scope(budget):
            h = plan_approach(g, start, target, goal).approach_heading
    except GuidanceError as exc:
        # refused only when the object is cut off from the start; otherwise
        # (an object inside the formation's clearance of the start, say) the
        # mission flies the phase's point guidance until a plan succeeds
        if not connected(start.point, target, g.obstacles, g.boundary, g.config.clearance_m):
            why = exc.reason
            if isinstance(exc, SearchBudgetError):
                why = (
                    f"no passage {2.0 * g.config.clearance_m:.1f} m wide (twice the formation's "
                    "clearance) joins it to the start"
                )
            raise ConfigError("target", target, f"no flyable approach path: {why}") from None
        h = math.atan2(target[1] - start.y, target[0] - start.x)
    past = scn.supervisor.overtake_past_m
    depth = SupervisorTuning().steer_depth_rope_fraction * scn.rope.length_m
    depth = depth if scn.rope.enabled else 0.0

    def transport_from(heading: float) -> GuidanceError | None:
        start = PathPose(
            target[0] + past * math.cos(heading), target[1] + past * math.sin(heading), heading
        )
        try:
            with search_budget_scope(budget):
                plan_transport(g, start, target, goal, depth)
        except GuidanceError as exc:
            return exc
        return None

    first = transport_from(h)
    if first is None or isinstance(first, SearchBudgetError):
        return  # a spent search budget proves nothing: the mission plans on
    # the transport starts wherever the capture leaves the formation: refuse the
    # goal only when no passage of the clearance joins it to the object, or no
    # heading the formation could leave the object on gives a transport path
    if not connected(target, goal, g.obstacles, g.boundary, g.config.clearance_m):
        raise ConfigError(
            "goal",
            goal,
            f"goal unreachable: no passage {2.0 * g.config.clearance_m:.1f} m wide (twice the "
            "formation's clearance) joins it to the target",
        )
    for heading in heading_candidates(h, g.config.heading_step_rad, math.pi)[1:]:
        failed = transport_from(heading)
        if failed is None or isinstance(failed, SearchBudgetError):
            return
    raise ConfigError(
        "goal", goal, f"goal unreachable from every heading at the target: {first.reason}"
    )


def _check_lengths(scn: Scenario) -> None:
    """Every length of ``[supervisor]`` and ``[guidance]`` fits in the local frame.

    A field in metres (its name ends in ``_m``) longer than
    :data:`LOCAL_RANGE_M` reaches past the frame every position must fit in
    (a 1e300 m overtake leg puts the formation's aim point off any map, and
    the planner's arithmetic overflows there).

    Raises:
        ConfigError: naming the first such ``supervisor.<length>`` or
            ``guidance.<length>`` field.
    """
    for table, values in (("supervisor", scn.supervisor), ("guidance", scn.guidance.params)):
        for f in dataclasses.fields(values):
            value = getattr(values, f.name)
            if f.name.endswith("_m") and value is not None and not value <= LOCAL_RANGE_M:
                raise ConfigError(
                    f"{table}.{f.name}",
                    value,
                    f"must be <= {LOCAL_RANGE_M:.0f} m, the range of the local frame",
                )


def check_scenario(scn: Scenario) -> Scenario:
    """The whole-mission checks of a scenario whose fields are valid.

    Bounds and their origins (``docs/scenario.md`` lists them all):

    * positions, and the supervisor's and guidance's lengths, within
      :data:`LOCAL_RANGE_M` (of the origin); hull centres at
      least one hull length apart; the target clear of both hulls and outside
      the goal radius;
    * with the rope: the sterns' start gap at most the rope's length; the
      rope longer than the distance task's bound and than the object's
      circumference; the object at least as wide as the rope is thick and
      floating no deeper than its diameter; the rope floating, its segments
      longer than thick, stiffer than one hull's thrust and soft enough for
      the stern coupling at ``dt``;
    * ``dt`` a whole number of microseconds dividing every acting layer's
      period; at most :data:`MAX_STEPS` steps; reports at most one per step;
    * the merger faster than the low-level loop's command timeout, the
      control loop not slower than the heading loop's time constant, the stop
      speed below ``v_max``; the link within the peer timeout; delays shorter
      than the mission;
    * the boats can make way against current and wind
      (:func:`drift_speed_made_good`);
    * the solver installed, whatever ``controller.kind``; no guidance speed
      above the hull's top speed; with planned guidance, the transport's
      distance bound above the collision bound;
    * with obstacles, a boundary or planned guidance: no obstacle on a start,
      the target or the goal, the boundary containing them, and a first
      approach and transport path (:func:`_check_guidance`).

    Raises:
        ConfigError: naming the field of the first violated bound.
    """
    _check_lengths(scn)
    _check_geometry(scn)
    _check_rope(scn)
    _check_clock(scn)
    _check_timing(scn)
    _check_drift(scn)
    _check_solver(scn)
    _check_guidance_speeds(scn)
    _check_transport_distance(scn)
    if scn.guidance.mode == "planned" or scn.obstacles or scn.boundary is not None:
        _check_guidance(scn)
    return scn


def scenario_warnings(scn: Scenario) -> list[ScenarioWarning]:
    """Possible but unusual values of a valid scenario, one warning each.

    * the boats make good less than half of ``v_max`` against the worst
      current and wind;
    * the mission is shorter than the formation needs at ``v_max`` to reach
      the target and then the goal;
    * the object is deeper than its radius (draft m / (rho pi R^2)): the
      floating-disc model underestimates its drag;
    * noise of the fixes (GPS, target) of half the rope's length or more;
    * the link's latency plus three jitter deviations reaches the peer timeout;
    * obstacles or a boundary with point guidance: nothing plans around them
      (only the merger's obstacle tasks act, late, and nothing keeps to the shore);
    * a planned guidance speed above ``controller.v_max``.
    """
    out: list[ScenarioWarning] = []
    v_max = scn.controller.v_max
    env = scn.environment
    made_good = min(v_max, drift_speed_made_good(env))
    if made_good < 0.5 * v_max:
        current_loss = math.hypot(*env.current) + DRIFT_SIGMAS * env.current_variation
        wind_loss = TOP_SPEED_MPS - head_wind_speed(
            math.hypot(*env.wind) + DRIFT_SIGMAS * env.wind_gust_std
        )
        out.append(
            ScenarioWarning(
                "environment.current" if current_loss >= wind_loss else "environment.wind",
                f"against this current and wind the boats make good only {made_good:.2f} m/s "
                f"(half of v_max = {v_max} m/s or less): the mission may run to its time limit",
            )
        )
    px, py = scn.local(scn.port)
    sx, sy = scn.local(scn.starboard)
    target, goal = scn.local(scn.target), scn.local(scn.goal)
    path = math.dist(((px + sx) / 2.0, (py + sy) / 2.0), target) + math.dist(target, goal)
    needed = path / v_max
    if scn.mission.duration_s < needed:
        out.append(
            ScenarioWarning(
                "mission.duration_s",
                f"{scn.mission.duration_s:g} s is shorter than the {needed:.0f} s the formation "
                f"needs at v_max to cover the {path:.0f} m to the target and the goal",
            )
        )
    tg = scn.target
    if scn.rope.enabled and (draft := _draft(tg)) > tg.radius_m:
        out.append(
            ScenarioWarning(
                "target.mass_kg",
                f"the object floats {draft:.2f} m deep, deeper than its radius: the "
                "floating-disc model underestimates its drag",
            )
        )
    half_rope = 0.5 * scn.rope.length_m
    for field, noise in (
        ("sensors.gps_noise_m", scn.sensors.gps_noise_m),
        ("target.noise_m", tg.noise_m if tg.active else 0.0),
    ):
        if noise >= half_rope:
            out.append(
                ScenarioWarning(
                    field,
                    f"{noise:g} m of noise is half the rope's length or more: positions "
                    "will not tell whether the object is inside the cage",
                )
            )
    lk, timeout = scn.link, scn.supervisor.peer_timeout_s
    if lk.latency_s + 3.0 * lk.jitter_s >= timeout:
        out.append(
            ScenarioWarning(
                "link.jitter_s",
                f"latency plus three jitter deviations reaches the peer timeout ({timeout} s): "
                "late messages will make the vessels hold",
            )
        )
    if scn.guidance.mode == "point" and (scn.obstacles or scn.boundary is not None):
        out.append(
            ScenarioWarning(
                "guidance.mode",
                "point guidance does not plan around obstacles or the boundary (only the "
                "merger's obstacle and boundary tasks act, close to each buoy and the shore, "
                'and the aim point is kept inside the shore): use mode = "planned"',
            )
        )
    if scn.guidance.mode == "planned":
        for name, speed in _guidance_speeds(scn):
            if speed > v_max:
                out.append(
                    ScenarioWarning(
                        f"guidance.{name}",
                        f"{speed:g} m/s is above controller.v_max = {v_max:g} m/s: the "
                        "merger's speed bound, not the guidance, limits the boats",
                    )
                )
    return out


def _guidance_speeds(scn: Scenario) -> list[tuple[str, float]]:
    """The planned guidance's speed parameters [m/s] (not the current thresholds)."""
    params = scn.guidance.params
    return [
        (f.name, float(getattr(params, f.name)))
        for f in dataclasses.fields(params)
        if f.name.endswith("_mps") and f.name not in _CURRENT_THRESHOLDS
    ]


#: Guidance fields in m/s that are current speeds, not boat speeds.
_CURRENT_THRESHOLDS = ("current_threshold_mps", "final_leg_upstream_mps")


def _check_guidance_speeds(scn: Scenario) -> None:
    """No guidance speed above the hull's top speed.

    Raises:
        ConfigError: naming the first such ``guidance.<speed>`` field.
    """
    for name, speed in _guidance_speeds(scn):
        if speed > TOP_SPEED_MPS:
            raise ConfigError(
                f"guidance.{name}", speed, f"must be <= the hull's top speed {TOP_SPEED_MPS:g} m/s"
            )


def _check_transport_distance(scn: Scenario) -> None:
    """The transport's distance bound above the collision bound (planned guidance).

    Raises:
        ConfigError: naming ``guidance.transport_distance_m``.
    """
    close = scn.guidance.params.transport_distance_m
    collision = scn.supervisor.collision_bound_m
    if scn.guidance.mode == "planned" and close is not None and close <= collision:
        raise ConfigError(
            "guidance.transport_distance_m",
            close,
            f"must be > supervisor.collision_bound_m ({collision} m): the distance and "
            "collision tasks would leave the boats no separation (set it to "
            "supervisor.distance_bound_m to keep that bound in TRANSPORT)",
        )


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


def _origin(origin: object) -> tuple[float, float]:
    if not isinstance(origin, dict) or set(origin) != {"lat", "lon"}:
        raise ConfigError("origin", origin, "needs exactly lat and lon [deg]")
    lat, lon = origin["lat"], origin["lon"]
    for field, value, bound in (
        ("origin.lat", lat, MAX_ORIGIN_LAT_DEG),
        ("origin.lon", lon, 180.0),
    ):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(field, value, f"must be a number, not {type(value).__name__}")
        if not (math.isfinite(value) and -bound <= value <= bound):
            why = " (the local frame must not reach a pole)" if field == "origin.lat" else ""
            raise ConfigError(field, value, f"must be within +-{bound:.6g} deg{why}")
    return (float(lat), float(lon))


def parse_scenario(data: dict[str, Any], name: str = "scenario") -> Scenario:
    """Validate a scenario given as nested dictionaries (the parsed TOML).

    Runs the type pass, the field validation and :func:`check_scenario`.

    Raises:
        ConfigError: naming the first invalid field.
    """
    if not isinstance(data, dict):
        raise ConfigError("scenario", type(data).__name__, "must be a table")
    raw = dict(data)
    origin = raw.pop("origin", None)
    if origin is not None:
        raw["origin"] = _origin(origin)
    raw.setdefault("name", name)
    strict_numbers(raw, Scenario, "")
    try:
        scn = Scenario.model_validate(raw)
    except ValidationError as exc:
        field, msg, value = _field_of(exc)
        raise ConfigError(field, value, msg) from None
    return check_scenario(scn)


def read_scenario_text(path: str | Path, field: str = "scenario") -> str:
    """The text of a scenario (or another TOML input) file.

    Raises:
        ConfigError: on ``field``: a missing path, not a regular file, larger
            than :data:`MAX_FILE_BYTES`, unreadable, with a byte-order mark, or
            not UTF-8.
    """
    p = Path(path)
    try:
        if p.is_dir():
            raise ConfigError(field, str(p), "is a directory, not a scenario file")
        if not p.exists():
            raise ConfigError(field, str(p), "no such file")
        if not p.is_file():
            raise ConfigError(field, str(p), "not a regular file")
        if p.stat().st_size > MAX_FILE_BYTES:
            raise ConfigError(
                field, str(p), f"larger than {MAX_FILE_BYTES} bytes: not a scenario file"
            )
        raw = p.read_bytes()
    except ConfigError:  # a ValueError too: one of the checks above, already one line
        raise
    except OSError as exc:
        raise ConfigError(field, str(p), f"cannot read file: {exc.strerror}") from None
    except ValueError as exc:  # e.g. an embedded NUL in the path
        raise ConfigError(field, str(p), f"unusable path: {exc}") from None
    for bom, label in (
        (b"\xef\xbb\xbf", "UTF-8"),
        (b"\xff\xfe", "UTF-16"),
        (b"\xfe\xff", "UTF-16"),
    ):
        if raw.startswith(bom):
            raise ConfigError(
                field,
                str(p),
                f"starts with a {label} byte-order mark: save it as UTF-8 without BOM",
            )
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            field,
            str(p),
            f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start})",
        ) from None


def load_toml(path: str | Path, field: str = "scenario") -> dict[str, Any]:
    """A TOML file's tables, read with :func:`read_scenario_text`'s checks.

    Raises:
        ConfigError: on ``field``: unreadable or undecodable file, invalid TOML,
            nested too deeply.
    """
    p = Path(path)
    text = read_scenario_text(p, field)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(field, str(p), f"invalid TOML: {exc}") from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise ConfigError(field, str(p), f"invalid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(field, str(p), "invalid TOML: nested too deeply") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Raises:
        ConfigError: unreadable or undecodable file (:func:`read_scenario_text`),
            invalid TOML or an invalid field.
    """
    p = Path(path)
    return parse_scenario(load_toml(p), name=p.stem)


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
