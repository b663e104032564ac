import math

import pytest

from hqp_caging.app.campaign.generators import (
    GENERATORS,
    ScenarioParams,
    describe,
    generate,
    make_scenario,
    scenario_hash,
)
from hqp_caging.app.scenario import Scenario, default_scenario
from hqp_caging.errors import ConfigError


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_every_generator_is_reproducible_and_validated(name: str) -> None:
    """The same (name, count, seed) gives the same validated scenarios, names and hashes."""
    count = 1 if name == "paper" else 6
    a = generate(name, count, seed=11)
    b = generate(name, count, seed=11)
    assert len(a) == count
    assert all(isinstance(s, Scenario) for s in a)
    assert [s.name for s in a] == [s.name for s in b]
    assert [scenario_hash(s) for s in a] == [scenario_hash(s) for s in b]
    assert len({scenario_hash(s) for s in a}) == count  # no duplicate scenarios


@pytest.mark.parametrize("name", ["sweep", "field", "robustness"])
def test_random_generators_depend_on_their_seed(name: str) -> None:
    """A different seed gives a different set (the random generators do use it)."""
    a = {scenario_hash(s) for s in generate(name, 5, seed=0)}
    b = {scenario_hash(s) for s in generate(name, 5, seed=1)}
    assert a.isdisjoint(b)


def test_paper_generator_is_the_builtin_scenario() -> None:
    """``paper`` is default_scenario() itself."""
    (scn,) = generate("paper")
    assert scenario_hash(scn) == scenario_hash(default_scenario())


def test_robustness_set_matches_issue_4() -> None:
    """Targets in every direction, start 9-19 m, current <= 0.2 m/s, 30 % loss, 0.5 s latency."""
    n = 40
    params = [describe(s) for s in generate("robustness", n, seed=0)]
    sectors = {int(p["target_bearing_deg"] // (360.0 / n)) for p in params}
    assert sectors == set(range(n))  # one target in each 9-degree sector
    assert all(9.0 <= p["start_distance_m"] <= 19.0 for p in params)
    assert all(p["current_mps"] <= 0.2 + 1e-12 for p in params)
    assert max(p["current_mps"] for p in params) > 0.15
    dirs = sorted(p["current_dir_deg"] for p in params)
    assert max(b - a for a, b in zip(dirs, [*dirs[1:], dirs[0] + 360.0], strict=True)) < 60.0
    assert all(p["link_loss"] == 0.3 and p["link_latency_s"] == 0.5 for p in params)


def test_sweep_covers_its_ranges() -> None:
    """The joint sweep has targets behind the boats and stays inside every stated range."""
    params = [describe(s) for s in generate("sweep", 60, seed=0)]
    assert any(135.0 <= p["target_bearing_deg"] <= 225.0 for p in params)  # behind
    assert all(9.0 <= p["start_distance_m"] <= 19.0 for p in params)
    assert all(p["current_mps"] <= 0.2 + 1e-12 for p in params)
    assert all(p["wind_mps"] <= 5.0 + 1e-12 for p in params)
    assert all(0.0 <= p["link_loss"] <= 0.3 for p in params)
    assert all(0.05 <= p["link_latency_s"] <= 0.5 for p in params)


def test_field_set_covers_its_envelope() -> None:
    """Objects 25-60 m at any bearing, goals 35-180 m beyond, current <= 0.15, wind <= 3 m/s."""
    params = [describe(s) for s in generate("field", 80, seed=0)]
    assert any(135.0 <= p["target_bearing_deg"] <= 225.0 for p in params)  # behind
    assert all(25.0 <= p["target_distance_m"] <= 60.0 for p in params)
    assert all(35.0 <= p["goal_distance_m"] <= 180.0 for p in params)
    assert max(p["goal_distance_m"] for p in params) > 150.0  # long hauls drawn
    assert all(9.0 <= p["start_distance_m"] <= 15.0 for p in params)
    assert all(p["current_mps"] <= 0.15 + 1e-12 for p in params)
    assert all(p["wind_mps"] <= 3.0 + 1e-12 for p in params)


def test_describe_measures_what_make_scenario_placed() -> None:
    """describe() recovers the swept quantities from the scenario's fields."""
    p = ScenarioParams(
        bearing_deg=200.0,
        target_distance_m=33.0,
        start_distance_m=12.0,
        goal_distance_m=31.0,
        current_mps=0.15,
        current_dir_deg=250.0,
        wind_mps=4.0,
        wind_dir_deg=10.0,
        gps_noise_m=0.7,
        link_loss=0.2,
        link_latency_s=0.4,
    )
    d = describe(make_scenario(p, "x"))
    assert d["target_bearing_deg"] == pytest.approx(200.0)
    assert d["target_distance_m"] == pytest.approx(33.0)
    assert d["start_distance_m"] == pytest.approx(12.0)
    assert d["goal_distance_m"] == pytest.approx(31.0)
    assert d["current_mps"] == pytest.approx(0.15)
    assert d["current_dir_deg"] == pytest.approx(250.0)
    assert d["wind_mps"] == pytest.approx(4.0)
    assert d["wind_dir_deg"] == pytest.approx(10.0)
    assert (d["gps_noise_m"], d["link_loss"], d["link_latency_s"]) == (0.7, 0.2, 0.4)


def test_overrides_are_validated() -> None:
    """Overrides go through parse_scenario: a valid one applies, an invalid one names its field."""
    (scn,) = generate("bearing", 1, overrides={"mission": {"duration_s": 50.0}})
    assert scn.mission.duration_s == 50.0
    with pytest.raises(ConfigError, match=r"mission\.duration_s"):
        generate("bearing", 1, overrides={"mission": {"duration_s": math.nan}})


@pytest.mark.parametrize(
    ("name", "count", "field"),
    [("nope", 3, "--generator"), ("sweep", 0, "--count"), ("paper", 5, "--count")],
)
def test_bad_generator_requests_name_the_option(name: str, count: int, field: str) -> None:
    """An unknown generator or a bad count raises ConfigError naming the option."""
    with pytest.raises(ConfigError) as err:
        generate(name, count)
    assert err.value.field == field


def test_compare_overrides_reach_every_scenario() -> None:
    """``--duration`` and ``--no-rope`` set the fields of every generated scenario."""
    from hqp_caging.app.campaign.compare import CompareOptions, _scenarios

    base = _scenarios(CompareOptions(generator="robustness", count=3))
    assert all(scn.rope.enabled for scn, _ in base)  # the rope is on by default
    opts = CompareOptions(generator="robustness", count=3, duration_s=50.0, rope=False)
    scns = [scn for scn, _ in _scenarios(opts)]
    assert len(scns) == 3
    assert all(not s.rope.enabled and s.mission.duration_s == 50.0 for s in scns)
    # the geometry is the same set, only the overridden fields differ
    assert [s.target for s in scns] == [s.target for s, _ in base]
