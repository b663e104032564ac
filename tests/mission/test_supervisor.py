"""The per-vessel finite-state machine, on hand-made beliefs."""

from __future__ import annotations

import dataclasses
import math

import pytest

from hqp_caging.control.nsb import NSBMerger
from hqp_caging.control.tasks import (
    BarycenterTask,
    CollisionTask,
    CrossTask,
    DistanceTask,
    OrientationTask,
)
from hqp_caging.interfaces.estimate import StateEstimate
from hqp_caging.interfaces.peer import PeerMessage
from hqp_caging.interfaces.phase import Phase, peer_is_ahead
from hqp_caging.mission.agent import Agent
from hqp_caging.mission.config import SupervisorConfig
from hqp_caging.mission.supervisor import Belief, Supervisor, VesselInfo, cross_value, twisted

NORTH = math.pi / 2
TARGET = (0.0, 40.0)
GOAL = (30.0, 80.0)


def belief(
    t: float,
    port: tuple[float, float] = (-5.0, 0.0),
    stbd: tuple[float, float] = (5.0, 0.0),
    peer_phase: Phase = Phase.INIT,
    peer_ready: bool = True,
    silent: float = 0.2,
    heading: float = NORTH,
) -> Belief:
    """Belief of the port vessel."""
    return Belief(
        t=t,
        own=VesselInfo(port, (0.0, 0.0), heading),
        peer=VesselInfo(stbd, (0.0, 0.0), heading, phase=peer_phase, ready=peer_ready),
        peer_silent_s=silent,
        target=TARGET,
    )


def phase(sup: Supervisor) -> Phase:
    """The current phase (a call, so that type checkers do not narrow it)."""
    return sup.phase


def started() -> Supervisor:
    sup = Supervisor(role="port", goal=GOAL)
    sup.step(belief(0.0))
    assert phase(sup) == Phase.APPROACH
    return sup


def test_init_waits_for_peer() -> None:
    """INIT until the peer has reported that it is ready, then APPROACH; zero command."""
    sup = Supervisor(role="port", goal=GOAL)
    plan = sup.step(belief(0.0, peer_ready=False))
    assert phase(sup) == Phase.INIT
    assert plan.override == (0.0, 0.0)
    plan = sup.step(belief(1.0))
    assert phase(sup) == Phase.APPROACH
    assert plan.reason == "both vessels initialised"


def test_approach_plan_has_the_paper_priorities_and_targets_the_object() -> None:
    """APPROACH: collision > distance > cross > orientation > barycenter, goal = target."""
    plan = started().step(belief(1.0))
    kinds = [type(t) for t in plan.tasks]
    assert kinds == [CollisionTask, DistanceTask, CrossTask, OrientationTask, BarycenterTask]
    assert plan.barycenter_goal == TARGET
    assert plan.limits.backward_axis == pytest.approx(NORTH)  # formation faces north


def test_switches_on_own_threshold_then_overtake_then_transport() -> None:
    """Barycenter within 3 m -> OVERTAKE (goal ahead); 5 m past the target -> TRANSPORT."""
    sup = started()
    sup.step(belief(1.0, (-5.0, 38.0), (5.0, 38.0)))
    assert phase(sup) == Phase.OVERTAKE
    plan = sup.step(belief(2.0, (-5.0, 39.0), (5.0, 39.0)))
    assert plan.barycenter_goal[1] > TARGET[1] + 5.0  # a point ahead along the advance
    sup.step(belief(3.0, (-5.0, 45.5), (5.0, 45.5)))
    assert phase(sup) == Phase.TRANSPORT
    plan = sup.step(belief(4.0, (-5.0, 46.0), (5.0, 46.0)))
    assert plan.barycenter_goal == GOAL


@pytest.mark.parametrize(
    ("own", "own_attempt", "peer", "peer_attempt", "ahead"),
    [
        (Phase.APPROACH, 0, Phase.OVERTAKE, 0, True),
        (Phase.OVERTAKE, 0, Phase.DONE, 0, True),  # phases may be skipped
        (Phase.APPROACH, 0, Phase.APPROACH, 0, False),
        (Phase.TRANSPORT, 0, Phase.OVERTAKE, 0, False),
        (Phase.TRANSPORT, 0, Phase.APPROACH, 1, True),  # the peer's recapture
        (Phase.APPROACH, 1, Phase.TRANSPORT, 0, False),  # an older attempt
        (Phase.INIT, 0, Phase.APPROACH, 0, False),  # INIT ends only once ready
        (Phase.APPROACH, 0, Phase.EMERGENCY, 0, False),  # off the mission order
        (Phase.APPROACH, 0, Phase.HOLD, 1, False),
    ],
)
def test_a_peer_reporting_a_later_phase_is_followed_at_once(
    own: Phase, own_attempt: int, peer: Phase, peer_attempt: int, ahead: bool
) -> None:
    """The synchronisation rule, written once (peer_is_ahead): a vessel out of INIT
    follows a peer whose (attempt, phase) is later than its own, both on the mission
    order. The supervisor then switches to the peer's phase and attempt although its
    own errors are large, and the agent runs a tick as soon as such a message arrives."""
    assert peer_is_ahead(own, own_attempt, peer, peer_attempt) is ahead
    sup = Supervisor(role="port", goal=GOAL)
    sup.state.phase, sup.state.attempt = own, own_attempt
    b = belief(5.0, peer_phase=peer)
    assert b.peer is not None
    b = dataclasses.replace(
        b,
        own=dataclasses.replace(b.own, ready=False),
        peer=dataclasses.replace(b.peer, attempt=peer_attempt),
    )
    sup.step(b)
    assert (phase(sup), sup.attempt) == ((peer, peer_attempt) if ahead else (own, own_attempt))
    if ahead:
        assert sup.transitions[-1] == (5.0, peer, f"peer switched to {peer.name}")

    agent = Agent(
        "port",
        estimate=lambda: StateEstimate(5.0, -5.0, 0.0, NORTH, 0.0, 0.0, 0.0, 0.1, 0.1, False),
        command=lambda t, vx, vy: None,
        send=lambda t, m: None,
        supervisor=Supervisor(role="port", goal=GOAL),
        merger=NSBMerger(),
        target=TARGET,
    )
    agent.supervisor.state.phase, agent.supervisor.state.attempt = own, own_attempt
    msg = PeerMessage(
        "starboard", 1, 5.0, (5.0, 0.0), (0.0, 0.0), NORTH, peer, True, attempt=peer_attempt
    )
    agent.receive([msg], 5.0)
    assert len(agent.ticks) == (1 if ahead else 0)


def test_release_then_done_after_hold() -> None:
    """Within the release radius of the goal: RELEASE (stop), DONE after release_hold_s."""
    sup = started()
    sup.step(belief(1.0, peer_phase=Phase.TRANSPORT))
    sup.step(belief(2.0, (25.0, 80.0), (35.0, 80.0)))
    assert phase(sup) == Phase.RELEASE
    plan = sup.step(belief(4.0, (25.0, 80.0), (35.0, 80.0)))
    assert plan.override == (0.0, 0.0)
    sup.step(belief(7.5, (25.0, 80.0), (35.0, 80.0)))
    assert phase(sup) == Phase.DONE


def test_silent_peer_makes_the_vessel_hold_and_resume() -> None:
    """No peer message for longer than the timeout: HOLD at the current point; resume later."""
    sup = started()
    plan = sup.step(belief(10.0, silent=6.0))
    assert phase(sup) == Phase.HOLD
    assert "no message from peer" in plan.reason
    assert plan.override == (0.0, 0.0)  # at the hold point: inside the 2 m deadband
    drifted = sup.step(belief(11.0, port=(-5.0, -6.0), silent=7.0))
    assert drifted.override is not None
    assert drifted.override[1] > 0.0  # returns north toward the hold point
    sup.step(belief(12.0, silent=0.1))
    assert phase(sup) == Phase.APPROACH


def test_twisted_rope_triggers_emergency_then_resumes() -> None:
    """Both vessels see each other on the wrong side for 3 ticks: EMERGENCY; untwisted: resume."""
    sup = started()
    crossed = ((5.0, 0.0), (-5.0, 0.0))  # port east of starboard, both heading north
    for k in range(3):
        sup.step(belief(1.0 + k, *crossed))
    assert phase(sup) == Phase.EMERGENCY
    plan = sup.step(belief(4.0, *crossed))
    assert any(isinstance(t, CrossTask) for t in plan.tasks)
    assert not any(isinstance(t, OrientationTask) for t in plan.tasks)
    sup.step(belief(5.0))
    assert phase(sup) == Phase.APPROACH


def test_a_silent_peer_during_an_emergency_resumes_the_emergency_then_its_phase() -> None:
    """HOLD inside EMERGENCY: once the peer is heard again EMERGENCY resumes (still
    holding the barycenter where the crossing was found), and once untwisted the phase
    EMERGENCY interrupted resumes."""
    sup = started()
    crossed = ((5.0, 0.0), (-5.0, 0.0))
    for k in range(3):
        sup.step(belief(1.0 + k, *crossed))
    assert phase(sup) == Phase.EMERGENCY
    sup.step(belief(4.0, (15.0, 0.0), (5.0, 0.0), silent=6.0))
    assert phase(sup) == Phase.HOLD
    plan = sup.step(belief(5.0, *crossed))
    assert phase(sup) == Phase.EMERGENCY
    assert plan.barycenter_goal == (0.0, 0.0)
    sup.step(belief(6.0))
    assert phase(sup) == Phase.APPROACH
    assert [p for _, p, _ in sup.transitions] == [
        Phase.APPROACH,
        Phase.EMERGENCY,
        Phase.HOLD,
        Phase.EMERGENCY,
        Phase.APPROACH,
    ]


def test_twist_needs_both_vessels_on_the_wrong_side() -> None:
    """One vessel turned around is not a twist; both swapped is."""
    p = [-5.0, 0.0, 5.0, 0.0]
    import numpy as np

    arr = np.array(p)
    assert cross_value(arr, NORTH) == pytest.approx(-10.0)
    assert not twisted(arr, -NORTH, NORTH, 1.0)  # port reversed only
    assert twisted(arr, -NORTH, -NORTH, 1.0)  # both reversed: starboard on port's left


def test_large_turn_aims_the_barycenter_ahead_first() -> None:
    """Target behind: the barycenter goal is a point close ahead, not the target (turn first)."""
    sup = Supervisor(role="port", goal=GOAL, config=SupervisorConfig())
    sup.step(belief(0.0))
    b = Belief(
        0.0,
        VesselInfo((-5.0, 0.0), (0, 0), NORTH),
        VesselInfo((5.0, 0.0), (0, 0), NORTH, phase=Phase.APPROACH),
        0.1,
        (0.0, -40.0),
    )
    plan = sup.step(b)
    bary = next(t for t in plan.tasks if isinstance(t, BarycenterTask))
    assert plan.barycenter_goal == (0.0, -40.0)  # the mission goal, for the figures
    assert bary.desired[1] > 0.0  # the task's goal: a point close ahead
    assert math.dist(bary.desired, (0.0, 0.0)) <= SupervisorConfig().turn_lead_m + 1e-9


def test_the_turn_first_wheel_turns_faster_than_the_formation_otherwise() -> None:
    """A turn above turn_first_rad (target behind) feeds the orientation task the rate
    turn_first_rate_rad_s: slowed to the short lead, the formation can turn faster without
    a boat backing up, and a shorter wheel does not orbit the goal. A small turn keeps
    orientation_rate_rad_s."""
    cfg = SupervisorConfig()
    assert cfg.turn_first_rate_rad_s > cfg.orientation_rate_rad_s

    def rate(target: tuple[float, float]) -> float:
        sup = Supervisor(role="port", goal=GOAL, config=cfg)
        sup.step(belief(0.0))
        b = Belief(
            1.0,
            VesselInfo((-5.0, 0.0), (0, 0), NORTH),
            VesselInfo((5.0, 0.0), (0, 0), NORTH, phase=Phase.APPROACH),
            0.1,
            target,
        )
        task = next(t for t in sup.step(b).tasks if isinstance(t, OrientationTask))
        return abs(task.desired_rate[0])

    assert rate((-30.0, -30.0)) == pytest.approx(cfg.turn_first_rate_rad_s)
    assert rate((10.0, 40.0)) == pytest.approx(cfg.orientation_rate_rad_s)


def test_point_guidance_aims_the_barycenter_the_clearance_inside_the_shore() -> None:
    """An object 8 m off the east shore: the barycenter's point stays ``clearance_m`` inside."""
    from hqp_caging.guidance import Boundary
    from hqp_caging.mission.supervisor.setup import GuidanceSetup

    shore = Boundary(((-60.0, -20.0), (8.0, -20.0), (8.0, 120.0), (-60.0, 120.0)))
    guidance = GuidanceSetup(mode="point", boundary=shore)
    sup = Supervisor(role="port", goal=GOAL, guidance=guidance)
    sup.step(belief(0.0))
    plan = sup.step(belief(1.0))
    bary = next(t for t in plan.tasks if isinstance(t, BarycenterTask))
    assert guidance.config.clearance_m > 8.0  # the object is inside the clearance
    assert bary.desired[0] == pytest.approx(8.0 - guidance.config.clearance_m)
    assert bary.desired[1] == pytest.approx(TARGET[1], abs=1.0)
    free = Supervisor(role="port", goal=GOAL)  # without the shore: the object itself
    free.step(belief(0.0))
    plan = free.step(belief(1.0))
    bary = next(t for t in plan.tasks if isinstance(t, BarycenterTask))
    assert bary.desired[0] == pytest.approx(TARGET[0], abs=1.0)
