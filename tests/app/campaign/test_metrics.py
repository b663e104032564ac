import io
import math
from typing import Any

import numpy as np
import pytest

from hqp_caging.app.campaign.campaign import Progress
from hqp_caging.app.campaign.metrics import (
    METRICS,
    TIMING_COLUMNS,
    path_samples,
    run_metrics,
    thrust_power_full,
)
from hqp_caging.app.results import LinkCounts, MissionResult, MissionSummary
from hqp_caging.app.runner import run_mission
from hqp_caging.app.scenario import default_scenario
from hqp_caging.mission.records import TickRow, Transition


def _summary(controller: str = "hqp", solver: str = "daqp-hier") -> MissionSummary:
    return MissionSummary(
        scenario="test",
        controller=controller,
        solver=solver,
        seed=0,
        success=True,
        captured=True,
        delivered=True,
        lost=False,
        stop_reason="both vessels done",
        duration_s=10.0,
        time_to_deliver_s=8.0,
        final_goal_distance_m=1.0,
        release_goal_distance_m=1.0,
        min_distance_m=5.0,
        max_distance_m=21.0,
        crossed=False,
        max_speed_mps=1.6,
        max_backward_speed_mps=0.3,
        max_sog_mps=1.4,
        approach_made_good_mps=0.8,
        transport_made_good_mps=0.6,
        transitions=[],
        max_switch_gap_s=0.0,
        tick_us=100.0,
        merge_us=50.0,
        merger_fallbacks=0,
        wall_s=0.1,
        realtime_factor=100.0,
        link=LinkCounts(sent=10, lost=2, delivered=8),
    )


def _tick(t: float, vessel: str, **kw: Any) -> TickRow:
    row: dict[str, Any] = {
        "t": t,
        "vessel": vessel,
        "phase": "APPROACH",
        "est_x": 0.0,
        "est_y": 0.0,
        "est_psi": 0.0,
        "stale": False,
        "peer_x": 10.0,
        "peer_y": 0.0,
        "goal_x": 0.0,
        "goal_y": 50.0,
        "goal_angle": 1.5,
        "cmd_vx": 0.0,
        "cmd_vy": 1.0,
        "cmd_speed": 1.0,
        "cmd_backward": 0.0,
        "backend": "daqp-hier",
        "active": "orientation,barycenter",
        "saturated": False,
        "fallback": False,
        "note": "",
        "merge_us": 40.0,
    }
    row.update(kw)
    return TickRow.from_dict(row)


def _truth(sep: np.ndarray, motor: float) -> dict[str, np.ndarray]:
    n = len(sep)
    t = 0.1 * np.arange(n)
    port = np.zeros((n, 10))
    stbd = np.zeros((n, 10))
    port[:, 0] = stbd[:, 0] = t
    port[:, 2] = stbd[:, 2] = t  # both move north at 1 m/s
    stbd[:, 1] = sep
    port[:, 7:9] = stbd[:, 7:9] = motor
    return {"port": port, "starboard": stbd}


def _result(ticks: list[TickRow], sep: np.ndarray, motor: float = 1.0) -> MissionResult:
    transitions = [Transition(0.0, "port", "APPROACH", "")]
    return MissionResult(default_scenario(), _summary(), ticks, _truth(sep, motor), transitions)


def test_energy_is_the_propeller_law_integral() -> None:
    """Full thrust on 4 thrusters for 10 s gives 4 x T_fwd U_top x 10 s; half speed 1/8 of it."""
    sep = np.full(101, 10.0)  # 0..10 s at 10 Hz, 101 samples of 0.1 s
    full = run_metrics(_result([], sep, motor=1.0))["energy_J"]
    assert thrust_power_full() == pytest.approx(4.9 * 1.5, rel=0.02)
    assert full == pytest.approx(4 * thrust_power_full() * 10.1)
    half = run_metrics(_result([], sep, motor=-0.5))["energy_J"]
    assert half == pytest.approx(full / 8.0)


def test_path_length_and_distance_violations_from_truth() -> None:
    """Path = both boats' distance travelled; time below 8 m / above 20 m counted while moving."""
    steady = run_metrics(_result([], np.full(101, 10.0)))
    assert steady["path_length_m"] == pytest.approx(2 * 10.0)  # 10 s north at 1 m/s, twice
    assert not steady["close"] and not steady["far"] and steady["close_s"] == 0.0
    sep = np.full(101, 10.0)
    sep[10:20] = 7.0  # 1 s too close
    sep[50:53] = 21.0  # 0.3 s beyond the rope
    m = run_metrics(_result([], sep))
    assert m["close"] and m["far"]
    assert m["close_s"] == pytest.approx(1.0)
    assert m["far_s"] == pytest.approx(0.3)


def test_speed_and_backward_violations_are_counted_per_tick() -> None:
    """Speed > v_max + 1e-6 counts; backward > 0.05 m/s counts only in TRANSPORT."""
    ticks = [
        _tick(1.0, "port", cmd_speed=1.5 + 1e-7),  # within the tolerance
        _tick(1.0, "starboard", cmd_speed=1.5 + 1e-5),  # violation
        _tick(2.0, "port", phase="TRANSPORT", cmd_backward=0.06),  # backward
        _tick(2.0, "starboard", phase="TRANSPORT", cmd_backward=0.04),  # below threshold
        _tick(3.0, "port", phase="OVERTAKE", cmd_backward=0.5),  # not TRANSPORT
    ]
    m = run_metrics(_result(ticks, np.full(40, 10.0)))
    assert m["speed_violations"] == 1
    assert m["backward_ticks"] == 1


def test_set_task_switches_count_entries_and_exits_per_boat() -> None:
    """Distance on, off, on again, cross on: 3 + 1 activations, 1 deactivation; no-merge skipped."""
    seq = [
        "orientation,barycenter",
        "distance,orientation,barycenter",
        "",  # no merge (override): not a deactivation
        "orientation,barycenter",
        "distance,cross,orientation,barycenter",
    ]
    ticks = [
        _tick(float(i), "port", active=a, backend="daqp-hier" if a else "")
        for i, a in enumerate(seq)
    ]
    ticks.append(_tick(0.0, "starboard", active="collision,barycenter"))
    m = run_metrics(_result(ticks, np.full(40, 10.0)))
    assert (m["set_activations"], m["set_deactivations"]) == (3 + 1, 1)


def test_fallbacks_and_failures_come_from_the_backend_column() -> None:
    """Another backend answering is a fallback; NSB/zero answering is also a failure."""
    ticks = [
        _tick(1.0, "port"),
        _tick(2.0, "port", backend="quadprog", note="daqp-hier: declined"),
        _tick(3.0, "port", backend="nsb", note="..."),
        _tick(4.0, "port", backend="zero", note="..."),
        _tick(5.0, "starboard", backend="", note="tick failed safely: p: NaN"),
    ]
    m = run_metrics(_result(ticks, np.full(40, 10.0)))
    assert m["solver_fallbacks"] == 3
    assert m["solver_failures"] == 3
    assert m["merge_ticks"] == 4


def test_metrics_of_a_real_mission_cover_every_metric_column() -> None:
    """A real (short) mission gives a finite value for every non-timing metric it defines."""
    scn = default_scenario()
    res = run_mission(scn, controller="nsb", seed=0, progress=None)
    m = run_metrics(res, [10.0, 20.0, 30.0])
    assert set(METRICS) - {"wall_s"} <= set(m)
    assert m["merge_us_median"] == 20.0
    assert m["success"] is True and m["speed_violations"] == 0
    assert "worker" in TIMING_COLUMNS
    p = path_samples(res)
    assert p["t"][0] == 0.0 and p["t"][-1] == pytest.approx(res.truth["port"][-1, 0])
    assert len(p["t"]) == len(p["x_port"]) == len(p["y_starboard"])


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_shows_an_estimate_of_the_time_left_on_a_terminal_only() -> None:
    """On a terminal the progress line counts runs and failures and gives the time left."""
    tty = _Tty()
    bar = Progress(4, tty, slots=2)
    assert math.isnan(bar.eta_s())
    bar.update(ok=True)
    bar.update(ok=False)
    assert bar.eta_s() >= 0.0
    bar.update(ok=True)
    bar.update(ok=True)
    bar.close()
    text = tty.getvalue()
    assert "4/4 runs, 1 failed" in text and "left" in text
    plain = io.StringIO()  # a pipe or a file: nothing written
    quiet = Progress(2, plain)
    quiet.update(ok=True)
    quiet.close()
    assert plain.getvalue() == ""
