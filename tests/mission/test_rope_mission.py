"""The mission with rope and object: capture, delivery, recapture, feed-forward."""

from __future__ import annotations

import math

import pytest

from hqp_caging.lowlevel import TELEMETRY_COLUMNS, LowLevelController
from hqp_caging.mission import run_mission
from hqp_caging.scenario import default_scenario
from hqp_caging.sim.estimator import StateEstimate
from hqp_caging.sim.params import derive_params
from hqp_caging.supervisor import Belief, Phase, Supervisor, VesselInfo

NORTH = math.pi / 2


@pytest.mark.parametrize("controller", ["hqp", "nsb"])
def test_default_mission_captures_and_delivers_the_object(controller: str) -> None:
    """Rope and object on (the default): captured, delivered within 3 m, never lost."""
    res = run_mission(default_scenario(), controller=controller, seed=1, progress=None)
    s = res.summary
    assert s["captured"] is True
    assert s["delivered"] is True
    assert s["lost"] is False
    assert s["object_goal_distance_m"] <= 3.0
    assert 0.0 < s["max_rope_tension_n"] < 200.0
    assert "rope" in res.truth
    assert res.truth["rope_nodes"].shape[1] == 1 + 2 * (res.scenario.rope.segments + 1)


def test_without_rope_the_barycenter_is_delivered() -> None:
    """[rope] enabled = false: the paper's rehearsal, success = barycenter delivered."""
    res = run_mission(default_scenario().without_rope(), controller="hqp", seed=0, progress=None)
    assert res.summary["success"]
    assert "rope" not in res.truth
    assert "max_rope_tension_n" not in res.summary


def belief(
    t: float,
    port: tuple[float, float],
    stbd: tuple[float, float],
    target: tuple[float, float],
    peer_phase: Phase = Phase.APPROACH,
    attempt: int = 0,
) -> Belief:
    return Belief(
        t=t,
        own=VesselInfo(port, (0.0, 0.0), NORTH),
        peer=VesselInfo(stbd, (0.0, 0.0), NORTH, phase=peer_phase, attempt=attempt),
        peer_silent_s=0.1,
        target=target,
    )


def phase(sup: Supervisor) -> Phase:
    """The current phase (a call, so that type checkers do not narrow it)."""
    return sup.phase


def caging_supervisor() -> Supervisor:
    sup = Supervisor(role="port", goal=(0.0, 100.0), caging=True)
    sup.step(belief(0.0, (-5.0, 0.0), (5.0, 0.0), (0.0, 30.0), peer_phase=Phase.INIT))
    return sup


def test_transport_waits_for_the_object_to_be_caged() -> None:
    """OVERTAKE ends only once the object (its report) is behind the boats, between them."""
    sup = caging_supervisor()
    sup.step(belief(1.0, (-5.0, 28.0), (5.0, 28.0), (0.0, 30.0)))
    assert phase(sup) == Phase.OVERTAKE
    # 6 m past, but the object is off to the side: not caged
    sup.step(belief(2.0, (-5.0, 36.0), (5.0, 36.0), (12.0, 30.0)))
    sup.step(belief(3.0, (-5.0, 36.0), (5.0, 36.0), (12.0, 30.0)))
    assert phase(sup) == Phase.OVERTAKE
    for k in range(3):
        sup.step(belief(4.0 + k, (-5.0, 36.0), (5.0, 36.0), (0.0, 30.0)))
    assert phase(sup) == Phase.TRANSPORT


def test_loss_during_transport_sends_both_back_to_approach() -> None:
    """The object outside the U for lost_ticks: APPROACH with a new attempt; a peer that
    is still in TRANSPORT of the old attempt does not pull it back."""
    sup = caging_supervisor()
    sup.step(belief(1.0, (-5.0, 28.0), (5.0, 28.0), (0.0, 30.0)))
    for k in range(3):
        sup.step(belief(2.0 + k, (-5.0, 36.0), (5.0, 36.0), (0.0, 30.0)))
    assert phase(sup) == Phase.TRANSPORT
    for k in range(sup.config.lost_ticks):
        sup.step(
            belief(10.0 + k, (-5.0, 40.0), (5.0, 40.0), (30.0, 30.0), peer_phase=Phase.TRANSPORT)
        )
    assert phase(sup) == Phase.APPROACH
    assert sup.attempt == 1
    assert "recapture" in sup.transitions[-1][2]
    sup.step(belief(30.0, (-5.0, 40.0), (5.0, 40.0), (30.0, 30.0), peer_phase=Phase.TRANSPORT))
    assert phase(sup) == Phase.APPROACH
    # a peer that moved on in the new attempt is followed
    sup.step(
        belief(31.0, (-5.0, 40.0), (5.0, 40.0), (30.0, 30.0), peer_phase=Phase.OVERTAKE, attempt=1)
    )
    assert phase(sup) == Phase.OVERTAKE


def test_stalled_transport_makes_a_new_pass_and_resumes() -> None:
    """The object hanging 7 m from the goal for transport_stall_s: a new pass (OVERTAKE,
    new attempt, the run measured from the barycenter), then TRANSPORT again once the
    formation has run overtake_past_m with the object still caged. Far from the goal
    (>= half a rope length), or while the object still approaches it, no new pass."""
    sup = Supervisor(role="port", goal=(0.0, 60.0), caging=True)
    sup.step(belief(0.0, (-5.0, 0.0), (5.0, 0.0), (0.0, 30.0), peer_phase=Phase.INIT))
    sup.step(belief(1.0, (-5.0, 28.0), (5.0, 28.0), (0.0, 30.0)))
    for k in range(3):
        sup.step(belief(2.0 + k, (-5.0, 36.0), (5.0, 36.0), (0.0, 30.0)))
    assert phase(sup) == Phase.TRANSPORT
    stall = sup.config.transport_stall_s
    # progress: the object comes 1 m closer every 10 s -> no new pass
    for k in range(int(stall / 10.0) + 3):
        y = 30.0 + 1.2 * k
        sup.step(belief(10.0 + 10.0 * k, (-5.0, y + 6.0), (5.0, y + 6.0), (0.0, y)))
    assert phase(sup) == Phase.TRANSPORT
    # stuck 7 m short of the goal (the boats hover near it, the object in the bight)
    t = 200.0
    while t < 200.0 + stall + 1.0 and phase(sup) == Phase.TRANSPORT:
        sup.step(belief(t, (-5.0, 59.0), (5.0, 59.0), (0.0, 53.0), peer_phase=Phase.TRANSPORT))
        t += 1.0
    assert phase(sup) == Phase.OVERTAKE
    assert t - 200.0 == pytest.approx(stall, abs=1.5)
    assert sup.attempt == 1
    assert "new pass" in sup.transitions[-1][2]
    # the object is 6 m behind the barycenter already; the run counts from where it began
    sup.step(
        belief(
            t + 1.0, (-5.0, 61.0), (5.0, 61.0), (0.0, 55.0), peer_phase=Phase.OVERTAKE, attempt=1
        )
    )
    assert phase(sup) == Phase.OVERTAKE
    for k in range(3):
        sup.step(
            belief(
                t + 2.0 + k,
                (-5.0, 65.0),
                (5.0, 65.0),
                (0.0, 54.0),
                peer_phase=Phase.OVERTAKE,
                attempt=1,
            )
        )
    assert phase(sup) == Phase.TRANSPORT
    assert "new pass" in sup.transitions[-1][2]
    # far from the goal no new pass, however long the stall
    far = Supervisor(role="port", goal=(0.0, 100.0), caging=True)
    far.step(belief(0.0, (-5.0, 0.0), (5.0, 0.0), (0.0, 30.0), peer_phase=Phase.INIT))
    far.step(belief(1.0, (-5.0, 28.0), (5.0, 28.0), (0.0, 30.0)))
    for k in range(3):
        far.step(belief(2.0 + k, (-5.0, 36.0), (5.0, 36.0), (0.0, 30.0)))
    for k in range(int(2 * stall)):
        far.step(
            belief(10.0 + k, (-5.0, 50.0), (5.0, 50.0), (0.0, 44.0), peer_phase=Phase.TRANSPORT)
        )
    assert phase(far) == Phase.TRANSPORT


def test_feedforward_adds_the_measured_pull_to_the_thrust() -> None:
    """A rope pulling 3 N astern raises the common-mode thrust demand by 3 N; a yaw moment
    is taken off the heading loop's demand; NaN is rejected and clears it."""
    params = derive_params()
    est = StateEstimate(0.0, 0.0, 0.0, NORTH, 0.0, 0.4, 0.0, 0.0, 0.0, False)

    def run(x: float, n: float) -> tuple[float, float]:
        ctl = LowLevelController(params)
        ctl.set_command(0.0, 0.0, 0.4)  # steady 0.4 m/s north: far from saturation
        ctl.set_feedforward(x, n)
        ctl.update(0.0, est)
        tel = dict(zip(TELEMETRY_COLUMNS, ctl.telemetry, strict=True))
        return tel["thrust"], tel["yaw_moment"]

    t0, n0 = run(0.0, 0.0)
    t1, n1 = run(-3.0, 0.5)
    assert t1 - t0 == pytest.approx(3.0, abs=1e-9)
    assert n1 - n0 == pytest.approx(-0.5, abs=1e-9)
    ctl = LowLevelController(params)
    assert not ctl.set_feedforward(math.nan, 0.0)
