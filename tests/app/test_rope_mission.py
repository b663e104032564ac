"""The mission with rope and object: capture, delivery, recapture, feed-forward."""

from __future__ import annotations

import dataclasses
import math

import pytest

from hqp_caging.app.runner import run_mission
from hqp_caging.app.scenario import default_scenario
from hqp_caging.control.lowlevel import TELEMETRY_COLUMNS, LowLevelController
from hqp_caging.interfaces.estimate import StateEstimate
from hqp_caging.interfaces.hull import derive_params
from hqp_caging.interfaces.phase import Phase
from hqp_caging.mission.supervisor import Belief, Supervisor, VesselInfo

NORTH = math.pi / 2


@pytest.mark.parametrize("controller", ["hqp", "nsb"])
def test_default_mission_captures_and_delivers_the_object(controller: str) -> None:
    """Rope and object on (the default): captured, delivered within 3 m, never lost."""
    res = run_mission(default_scenario(), controller=controller, seed=1, progress=None)
    s = res.summary
    assert s.captured is True
    assert s.delivered is True
    assert s.lost is False
    assert s.object is not None and s.object.object_goal_distance_m <= 3.0
    assert 0.0 < s.object.max_rope_tension_n < 200.0
    assert "rope" in res.truth
    assert res.truth["rope_nodes"].shape[1] == 1 + 2 * (res.scenario.rope.segments + 1)


def test_without_rope_the_barycenter_is_delivered() -> None:
    """[rope] enabled = false: the paper's rehearsal, success = barycenter delivered."""
    res = run_mission(default_scenario().without_rope(), controller="hqp", seed=0, progress=None)
    assert res.summary.success
    assert "rope" not in res.truth
    assert res.summary.object is None
    assert "max_rope_tension_n" not in res.summary.to_dict()


def belief(
    t: float,
    port: tuple[float, float],
    stbd: tuple[float, float],
    target: tuple[float, float],
    peer_phase: Phase = Phase.APPROACH,
    attempt: int = 0,
    target_velocity: tuple[float, float] = (0.0, 0.0),
    heading: float = NORTH,
) -> Belief:
    return Belief(
        t=t,
        own=VesselInfo(port, (0.0, 0.0), heading),
        peer=VesselInfo(stbd, (0.0, 0.0), heading, phase=peer_phase, attempt=attempt),
        peer_silent_s=0.1,
        target=target,
        target_velocity=target_velocity,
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


def transporting(goal: tuple[float, float] = (0.0, 100.0)) -> Supervisor:
    """A caging supervisor in TRANSPORT, boats at y = 36 (x = -5, 5), object at (0, 30)."""
    sup = Supervisor(role="port", goal=goal, caging=True)
    sup.step(belief(0.0, (-5.0, 0.0), (5.0, 0.0), (0.0, 30.0), peer_phase=Phase.INIT))
    sup.step(belief(1.0, (-5.0, 28.0), (5.0, 28.0), (0.0, 30.0)))
    for k in range(3):
        sup.step(belief(2.0 + k, (-5.0, 36.0), (5.0, 36.0), (0.0, 30.0)))
    assert phase(sup) == Phase.TRANSPORT
    return sup


def test_loss_is_judged_on_the_rope_reach_not_on_the_vessels_span() -> None:
    """Boats 10 m apart at y = 40 (sterns at y = 38.95), rope 20 m. In a turn the bight
    swings out: an object 3 m outside the starboard vessel's side and 5 m back is 3 m
    outside their span (lost by the span test) but within the rope's reach (focal sum
    18.6 m < 20 m): not lost, however long. Beyond the reach (13 m back: focal sum
    26.5 m) or 3 m in front of the sterns: lost after lost_ticks."""
    sup = transporting()
    for k in range(3 * sup.config.lost_ticks):
        sup.step(belief(10.0 + k, (-5.0, 40.0), (5.0, 40.0), (8.0, 35.0)))
    assert phase(sup) == Phase.TRANSPORT
    assert sup.state.evidence.uncaged_ticks == 0
    for target in ((3.0, 27.0), (0.0, 42.0)):
        lost = transporting()
        for k in range(lost.config.lost_ticks):
            lost.step(belief(10.0 + k, (-5.0, 40.0), (5.0, 40.0), target))
        assert phase(lost) == Phase.APPROACH, target
        assert "recapture" in lost.transitions[-1][2]


def test_an_object_already_inside_the_u_ends_the_approach() -> None:
    """After a (false) loss the object may still hang in the rope, several metres behind
    the boats: APPROACH, which would chase it forever, hands over to OVERTAKE once the
    report is inside the U for caged_confirm_ticks, and OVERTAKE at once to TRANSPORT."""
    sup = caging_supervisor()
    n = sup.config.caged_confirm_ticks
    for k in range(n - 1):
        sup.step(belief(1.0 + k, (-5.0, 16.0), (5.0, 16.0), (0.0, 8.0)))
    assert phase(sup) == Phase.APPROACH
    sup.step(belief(float(n), (-5.0, 16.0), (5.0, 16.0), (0.0, 8.0)))
    assert phase(sup) == Phase.OVERTAKE
    assert sup.transitions[-1][2] == "target already inside the U"
    sup.step(belief(n + 1.0, (-5.0, 16.5), (5.0, 16.5), (0.0, 8.5)))
    assert phase(sup) == Phase.TRANSPORT


def test_release_waits_for_the_closest_approach() -> None:
    """Object 1.9 m from the goal but still closing on it at 0.5 m/s (it will pass 0.3 m
    from it): no release; once it no longer gains 0.3 m in 3 s: release. An object that
    recedes from the goal within the pass margin is released too."""
    goal = (0.0, 60.0)
    sup = transporting(goal)
    sup.step(belief(10.0, (-5.0, 64.0), (5.0, 64.0), (0.3, 58.1), target_velocity=(0.0, 0.5)))
    assert phase(sup) == Phase.TRANSPORT
    sup.step(belief(11.0, (-5.0, 64.5), (5.0, 64.5), (0.3, 58.6), target_velocity=(0.0, 0.5)))
    assert phase(sup) == Phase.TRANSPORT
    sup.step(belief(12.0, (-5.0, 65.5), (5.0, 65.5), (0.3, 59.9), target_velocity=(0.0, 0.5)))
    assert phase(sup) == Phase.RELEASE
    assert sup.transitions[-1][2] == "object within release radius"
    # 2.2 m out, closing, then receding (the goal not yet behind the formation):
    # inside release_radius_m + release_pass_margin_m = 2.25 m, released as it recedes
    rec = transporting(goal)
    rec.step(belief(10.0, (-5.0, 64.0), (5.0, 64.0), (2.2, 59.9), target_velocity=(-0.3, 0.0)))
    assert phase(rec) == Phase.TRANSPORT
    rec.step(belief(11.0, (-5.0, 64.0), (5.0, 64.0), (2.2, 59.95), target_velocity=(0.3, 0.0)))
    assert phase(rec) == Phase.RELEASE
    assert rec.transitions[-1][2] == "goal passed within release margin"


def test_a_rebound_within_the_tracks_noise_does_not_release_a_closing_object() -> None:
    """Object 1.04 m from the goal, closing at 0.5 m/s; its estimate then falls back 0.5 m
    (beyond release_rebound_m) while the tracked velocity still closes. With a track good to
    0.6 m that is noise: no release (release_rebound_sigmas = 1); with an exact track (std
    0) it is a rebound: released, as before."""
    goal = (0.0, 60.0)
    steps = [((0.3, 59.0), 10.0), ((0.3, 58.5), 11.0)]
    released = {}
    for std in (0.6, 0.0):
        sup = transporting(goal)
        for target, t in steps:
            b = belief(t, (-5.0, 64.0), (5.0, 64.0), target, target_velocity=(0.0, 0.5))
            sup.step(dataclasses.replace(b, target_std_m=std))
        released[std] = phase(sup) == Phase.RELEASE
    assert released == {0.6: False, 0.0: True}
    # a rebound of 0.9 m, beyond the noise (0.2 + 0.6 m), releases it
    sup = transporting(goal)
    for target, t in [steps[0], ((0.3, 58.1), 11.0)]:
        b = belief(t, (-5.0, 64.0), (5.0, 64.0), target, target_velocity=(0.0, 0.5))
        sup.step(dataclasses.replace(b, target_std_m=0.6))
    assert phase(sup) == Phase.RELEASE
    assert sup.transitions[-1][2] == "object within release radius"


def test_an_object_held_near_the_goal_is_released_after_the_dwell() -> None:
    """The formation cannot hover: an object whose reports hang 2.05-2.35 m from the goal
    (mean 2.2 m < 2.25 m), not moving, is released after release_dwell_s, not before."""
    goal = (0.0, 60.0)
    sup = transporting(goal)
    dwell = sup.config.release_dwell_s
    t = 10.0
    while phase(sup) == Phase.TRANSPORT and t < 10.0 + 2 * dwell:
        r = 2.2 + (0.15 if int(t) % 2 else -0.15)
        sup.step(belief(t, (-5.0, 64.0), (5.0, 64.0), (r * 0.6, 60.0 - r * 0.8)))
        t += 1.0
    assert phase(sup) == Phase.RELEASE
    assert t - 11.0 == pytest.approx(dwell, abs=1.01)
    assert "held near the goal" in sup.transitions[-1][2]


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
