"""Scenario generators: the paper's scenario and seeded sweeps around it.

Every generator returns validated :class:`~hqp_caging.app.scenario.Scenario`
objects built with :func:`~hqp_caging.app.scenario.parse_scenario`, so a swept
value that the schema rejects raises :class:`~hqp_caging.errors.ConfigError`
at once, not in the middle of a campaign. The same ``(name, count, seed)``
always gives the same scenarios (same names, same hashes).

Geometry of the generated scenarios (local frame, x east, y north [m]): the
formation starts with its barycenter at the origin, both boats heading north,
port at ``(-d/2, 0)`` and starboard at ``(d/2, 0)``, ``d`` the start distance.
The target lies at ``target_distance_m`` from the origin, at ``bearing`` degrees
clockwise from the formation's heading (0 = ahead, 90 = to starboard, 180 =
behind). The goal lies ``goal_distance_m`` beyond the target, within 90 deg of
the same bearing (``field``: in any direction). Current and wind are ``[east, north]`` [m/s]; their
direction (``current_dir_deg``, ``wind_dir_deg``) is the compass direction
the water flows / the air blows *towards*.

Generators (``count`` scenarios each, ``seed`` for the random ones):

========================  ==================================================
``paper``                 the built-in Echo Park Lake scenario (one scenario)
``sweep``                 everything varied jointly at random: bearing 0-360,
                          start distance 9-19 m, current 0-0.2 m/s and wind
                          0-5 m/s from any direction, GPS noise 0.1-1 m,
                          link loss 0-30 %, latency 0.05-0.5 s
``field``                 a field trial's envelope at random: target 25-60 m
                          at any bearing, goal 35-180 m beyond it in any
                          direction, start distance 9-15 m, current
                          0-0.15 m/s, wind 0-3 m/s, GPS and link as sweep
``bearing``               target bearing evenly all around (incl. behind)
``start-distance``        start distance evenly over 9-19 m
``current``               current 0-0.2 m/s, directions spread all around
``wind``                  wind 0-5 m/s, directions spread all around
``gps-noise``             GPS white noise evenly over 0-2 m
``link``                  link loss 0-50 % x latency 0-1 s
``robustness``            the issue-4 robustness set: targets in every
                          direction (stratified bearing), start distance
                          9-19 m, current 0-0.2 m/s from any direction,
                          30 % message loss with 0.5 s latency
========================  ==================================================
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hqp_caging.app.scenario import Scenario, default_scenario, parse_scenario
from hqp_caging.errors import ConfigError
from hqp_caging.interfaces.geometry import yaw_to_compass_deg

__all__ = [
    "GENERATORS",
    "GeneratorSpec",
    "ScenarioParams",
    "describe",
    "generate",
    "make_scenario",
    "scenario_hash",
    "with_overrides",
]

#: Golden angle [deg]: successive directions i * GOLDEN_DEG spread evenly around the circle.
GOLDEN_DEG = 180.0 * (3.0 - math.sqrt(5.0))


@dataclass(frozen=True)
class ScenarioParams:
    """The swept quantities of one generated scenario.

    Attributes:
        bearing_deg: target bearing, clockwise from the formation heading [deg].
        target_distance_m: target distance from the start barycenter [m].
        start_distance_m: start distance between the boats [m].
        goal_distance_m: goal distance beyond the target [m].
        goal_turn_deg: goal direction relative to the target bearing [deg].
        current_mps: current speed [m/s].
        current_dir_deg: compass direction the current flows towards [deg].
        wind_mps: wind speed [m/s].
        wind_dir_deg: compass direction the wind blows towards [deg].
        gps_noise_m: GPS white-noise standard deviation [m].
        link_loss: probability that a peer message is lost [-].
        link_latency_s: peer-link latency [s].
    """

    bearing_deg: float = 10.0
    target_distance_m: float = 40.0
    start_distance_m: float = 10.0
    goal_distance_m: float = 35.0
    goal_turn_deg: float = 30.0
    current_mps: float = math.hypot(0.05, 0.02)  # the built-in scenario's current
    current_dir_deg: float = math.degrees(math.atan2(0.05, 0.02))
    wind_mps: float = math.hypot(1.5, -1.0)  # the built-in scenario's wind
    wind_dir_deg: float = math.degrees(math.atan2(1.5, -1.0))
    gps_noise_m: float = 0.5
    link_loss: float = 0.0
    link_latency_s: float = 0.1


def _vec(speed: float, compass_deg: float) -> list[float]:
    a = math.radians(compass_deg)
    return [round(speed * math.sin(a), 12), round(speed * math.cos(a), 12)]


def _deep_merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = v
    return out


def make_scenario(
    p: ScenarioParams, name: str, overrides: Mapping[str, Any] | None = None
) -> Scenario:
    """Build and validate the scenario of ``p`` (geometry in the module docstring).

    Args:
        p: swept quantities.
        name: scenario name.
        overrides: nested dictionary merged into the scenario before validation,
            e.g. ``{"mission": {"duration_s": 200.0}}``.

    Raises:
        ConfigError: naming the first invalid field.
    """
    b = math.radians(p.bearing_deg)
    tx, ty = p.target_distance_m * math.sin(b), p.target_distance_m * math.cos(b)
    g = math.radians(p.bearing_deg + p.goal_turn_deg)
    gx, gy = tx + p.goal_distance_m * math.sin(g), ty + p.goal_distance_m * math.cos(g)
    half = p.start_distance_m / 2.0
    data: dict[str, Any] = {
        "port": {"x": -half, "y": 0.0, "heading_deg": 0.0},
        "starboard": {"x": half, "y": 0.0, "heading_deg": 0.0},
        "target": {"x": round(tx, 9), "y": round(ty, 9)},
        "goal": {"x": round(gx, 9), "y": round(gy, 9)},
        "environment": {
            "current": _vec(p.current_mps, p.current_dir_deg),
            "wind": _vec(p.wind_mps, p.wind_dir_deg),
        },
        "sensors": {"gps_noise_m": p.gps_noise_m},
        "link": {"loss": p.link_loss, "latency_s": p.link_latency_s},
    }
    if overrides:
        data = _deep_merge(data, overrides)
    return parse_scenario(data, name=name)


def scenario_hash(scn: Scenario) -> str:
    """A 16-hex-digit digest of every field of ``scn`` (name included)."""
    text = json.dumps(scn.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def describe(scn: Scenario) -> dict[str, float]:
    """The swept quantities of any scenario, measured from its fields.

    Bearings are relative to the formation's advancing direction at the start
    (perpendicular to port -> starboard, as the orientation task defines it).
    """
    px, py = scn.local(scn.port)
    sx, sy = scn.local(scn.starboard)
    tx, ty = scn.local(scn.target)
    gx, gy = scn.local(scn.goal)
    bx, by = (px + sx) / 2.0, (py + sy) / 2.0
    heading = yaw_to_compass_deg(math.atan2(sy - py, sx - px) + math.pi / 2.0)
    target_bearing = math.degrees(math.atan2(tx - bx, ty - by))
    cur = scn.environment.current
    wind = scn.environment.wind
    return {
        "target_bearing_deg": round((target_bearing - heading) % 360.0, 6),
        "target_distance_m": math.hypot(tx - bx, ty - by),
        "start_distance_m": math.hypot(sx - px, sy - py),
        "goal_distance_m": math.hypot(gx - tx, gy - ty),
        "current_mps": math.hypot(*cur),
        "current_dir_deg": round(math.degrees(math.atan2(cur[0], cur[1])) % 360.0, 6),
        "wind_mps": math.hypot(*wind),
        "wind_dir_deg": round(math.degrees(math.atan2(wind[0], wind[1])) % 360.0, 6),
        "gps_noise_m": scn.sensors.gps_noise_m,
        "link_loss": scn.link.loss,
        "link_latency_s": scn.link.latency_s,
    }


Sampler = Callable[[int, np.random.Generator], list[ScenarioParams]]


@dataclass(frozen=True)
class GeneratorSpec:
    """A named generator.

    Attributes:
        name: generator name (``--generator``).
        description: one line for ``--help`` and the report.
        sample: ``(count, rng) -> params``, one per scenario.
        fixed_count: the number of scenarios if it is fixed (``paper``), else None.
    """

    name: str
    description: str
    sample: Sampler
    fixed_count: int | None = None


def _fractions(count: int) -> np.ndarray[Any, np.dtype[np.float64]]:
    """Evenly spaced values in [0, 1], ``count`` of them (0.5 for a single one)."""
    return np.linspace(0.0, 1.0, count) if count > 1 else np.array([0.5])


def _at_random(**ranges: tuple[float, float]) -> Sampler:
    """Every named field uniform over its range, drawn in the order given (one row per scenario)."""

    def sample(count: int, rng: np.random.Generator) -> list[ScenarioParams]:
        out = []
        for _ in range(count):
            u = rng.random(len(ranges))
            out.append(
                ScenarioParams(
                    **{
                        k: lo + (hi - lo) * float(x)
                        for (k, (lo, hi)), x in zip(ranges.items(), u, strict=True)
                    }
                )
            )
        return out

    return sample


#: The sweep: everything at random over the project's envelope.
_sweep = _at_random(
    bearing_deg=(0.0, 360.0),
    target_distance_m=(30.0, 40.0),
    start_distance_m=(9.0, 19.0),
    goal_distance_m=(30.0, 40.0),
    goal_turn_deg=(-90.0, 90.0),
    current_mps=(0.0, 0.2),
    current_dir_deg=(0.0, 360.0),
    wind_mps=(0.0, 5.0),
    wind_dir_deg=(0.0, 360.0),
    gps_noise_m=(0.1, 1.0),
    link_loss=(0.0, 0.3),
    link_latency_s=(0.05, 0.5),
)

#: Field-trial envelope: longer hauls in any direction, milder weather than the sweep.
_field = _at_random(
    bearing_deg=(0.0, 360.0),
    target_distance_m=(25.0, 60.0),
    start_distance_m=(9.0, 15.0),
    goal_distance_m=(35.0, 180.0),
    goal_turn_deg=(-180.0, 180.0),
    current_mps=(0.0, 0.15),
    current_dir_deg=(0.0, 360.0),
    wind_mps=(0.0, 3.0),
    wind_dir_deg=(0.0, 360.0),
    gps_noise_m=(0.1, 1.0),
    link_loss=(0.0, 0.3),
    link_latency_s=(0.05, 0.5),
)


def _robustness(count: int, rng: np.random.Generator) -> list[ScenarioParams]:
    out = []
    for i in range(count):
        u = rng.random(4)
        out.append(
            ScenarioParams(
                bearing_deg=360.0 * (i + u[0]) / count,  # one target per sector of 360/count deg
                start_distance_m=9.0 + 10.0 * u[1],
                current_mps=0.2 * u[2],
                current_dir_deg=360.0 * u[3],
                link_loss=0.3,
                link_latency_s=0.5,
            )
        )
    return out


def _grid(**ranges: tuple[float, float]) -> Sampler:
    """A deterministic sweep: each named field evenly over its range."""

    def sample(count: int, rng: np.random.Generator) -> list[ScenarioParams]:
        del rng  # deterministic grid
        fr = _fractions(count)
        return [
            ScenarioParams(**{k: lo + (hi - lo) * float(f) for k, (lo, hi) in ranges.items()})
            for f in fr
        ]

    return sample


def _bearing(count: int, rng: np.random.Generator) -> list[ScenarioParams]:
    del rng
    return [ScenarioParams(bearing_deg=360.0 * i / count) for i in range(count)]


def _directional(speed_field: str, dir_field: str, top: float) -> Sampler:
    def sample(count: int, rng: np.random.Generator) -> list[ScenarioParams]:
        del rng
        return [
            ScenarioParams(**{speed_field: top * float(f), dir_field: (i * GOLDEN_DEG) % 360.0})
            for i, f in enumerate(_fractions(count))
        ]

    return sample


def _link(count: int, rng: np.random.Generator) -> list[ScenarioParams]:
    del rng
    side = max(1, math.ceil(math.sqrt(count)))
    loss, lat = _fractions(side), _fractions(side)
    cells = [(0.5 * float(a), 1.0 * float(b)) for a in loss for b in lat]
    return [ScenarioParams(link_loss=a, link_latency_s=b) for a, b in cells[:count]]


def _paper(count: int, rng: np.random.Generator) -> list[ScenarioParams]:
    del count, rng
    return []  # handled by generate(): the built-in scenario itself


GENERATORS: dict[str, GeneratorSpec] = {
    g.name: g
    for g in (
        GeneratorSpec("paper", "the paper's Echo Park Lake scenario", _paper, fixed_count=1),
        GeneratorSpec("sweep", "bearing, distances, current, wind, GPS, link at random", _sweep),
        GeneratorSpec(
            "field",
            "object 25-60 m at any bearing, goal 35-180 m beyond it in any direction,"
            " current <= 0.15 m/s, wind <= 3 m/s",
            _field,
        ),
        GeneratorSpec("bearing", "target bearing evenly all around", _bearing),
        GeneratorSpec(
            "start-distance",
            "start distance evenly over 9-19 m",
            _grid(start_distance_m=(9.0, 19.0)),
        ),
        GeneratorSpec(
            "current",
            "current 0-0.2 m/s, directions all around",
            _directional("current_mps", "current_dir_deg", 0.2),
        ),
        GeneratorSpec(
            "wind",
            "wind 0-5 m/s, directions all around",
            _directional("wind_mps", "wind_dir_deg", 5.0),
        ),
        GeneratorSpec("gps-noise", "GPS noise evenly over 0-2 m", _grid(gps_noise_m=(0.0, 2.0))),
        GeneratorSpec("link", "link loss 0-50 % x latency 0-1 s", _link),
        GeneratorSpec(
            "robustness",
            "issue-4 set: all bearings, 9-19 m, current <= 0.2 m/s, 30 % loss, 0.5 s latency",
            _robustness,
        ),
    )
}


def generate(
    name: str,
    count: int | None = None,
    seed: int = 0,
    overrides: Mapping[str, Any] | None = None,
) -> list[Scenario]:
    """``count`` validated scenarios of generator ``name``, reproducible from ``seed``.

    Args:
        name: a key of :data:`GENERATORS`.
        count: number of scenarios (default: 1 for ``paper``, 100 otherwise).
        seed: seed of the random generators (grids ignore it).
        overrides: nested dictionary merged into every scenario (see
            :func:`make_scenario`), e.g. a shorter ``mission.duration_s``.

    Raises:
        ConfigError: unknown generator, bad count, or an invalid scenario field.
    """
    spec = GENERATORS.get(name)
    if spec is None:
        raise ConfigError(
            "--generator", name, "unknown generator; available: " + ", ".join(GENERATORS)
        )
    n = count if count is not None else (spec.fixed_count or 100)
    if not (isinstance(n, int) and n >= 1):
        raise ConfigError("--count", count, "must be an integer >= 1")
    if spec.fixed_count is not None and n != spec.fixed_count:
        raise ConfigError(
            "--count", count, f"generator {name!r} makes {spec.fixed_count} scenario(s)"
        )
    if not (isinstance(seed, int) and seed >= 0):
        raise ConfigError("--generator-seed", seed, "must be an integer >= 0")
    if name == "paper":
        scn = default_scenario()
        return [with_overrides(scn, overrides) if overrides else scn]
    rng = np.random.default_rng([seed, 6])
    params = spec.sample(n, rng)
    tag = f"{name}-s{seed}" if spec.sample in (_sweep, _field, _robustness) else name
    return [make_scenario(p, f"{tag}-{i:04d}", overrides) for i, p in enumerate(params)]


def with_overrides(scn: Scenario, overrides: Mapping[str, Any]) -> Scenario:
    """``scn`` with ``overrides`` (nested dictionary) merged in, validated again.

    Raises:
        ConfigError: naming the first invalid field.
    """
    return parse_scenario(_deep_merge(_scenario_dict(scn), overrides), name=scn.name)


def _scenario_dict(scn: Scenario) -> dict[str, Any]:
    data: dict[str, Any] = scn.model_dump(mode="json")
    lat, lon = data.pop("origin")
    data["origin"] = {"lat": lat, "lon": lon}
    for key in ("port", "starboard", "target", "goal"):
        data[key] = {k: v for k, v in data[key].items() if v is not None}
    return data
