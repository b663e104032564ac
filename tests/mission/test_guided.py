"""Planned guidance in the supervisor: paths, re-plans, both vessels' agreement."""

from __future__ import annotations

import dataclasses
import math

import pytest

from hqp_caging.control.tasks import BarycenterTask, DistanceTask, OrientationTask
from hqp_caging.errors import ConfigError, GuidanceError
from hqp_caging.guidance import Circle, GuidanceConfig, LosFollower, Path, Pose, SpeedProfile
from hqp_caging.interfaces.phase import Phase
from hqp_caging.mission.supervisor import Belief, Supervisor, VesselInfo
from hqp_caging.mission.supervisor.guided import (
    MISS_REASON,
    last_turn,
    plan_approach,
    plan_transport,
)
from hqp_caging.mission.supervisor.setup import GuidanceSetup

TARGET = (0.0, 40.0)
GOAL = (30.0, 80.0)
PLANNED = GuidanceSetup(mode="planned")
#: Planned guidance with the references as the follower gives them (no governor).
UNGOVERNED = GuidanceSetup(mode="planned", config=GuidanceConfig(reference_governor=False))


def belief(
    t: float,
    bary: tuple[float, float],
    heading: float,
    role: str = "port",
    peer_offset: tuple[float, float] = (0.0, 0.0),
    peer_phase: Phase = Phase.APPROACH,
    target: tuple[float, float] = TARGET,
    target_velocity: tuple[float, float] = (0.0, 0.0),
) -> Belief:
    """A belief of ``role`` with the formation 10 m wide at ``bary`` facing ``heading``.

    The peer's report is off by ``peer_offset`` [m] (its estimate differs).
    """
    lx, ly = -math.sin(heading), math.cos(heading)  # the formation's left
    port = (bary[0] + 5.0 * lx, bary[1] + 5.0 * ly)
    stbd = (bary[0] - 5.0 * lx, bary[1] - 5.0 * ly)
    own, peer = (port, stbd) if role == "port" else (stbd, port)
    peer = (peer[0] + peer_offset[0], peer[1] + peer_offset[1])
    return Belief(
        t=t,
        own=VesselInfo(own, (0.0, 0.0), heading),
        peer=VesselInfo(peer, (0.0, 0.0), heading, phase=peer_phase),
        peer_silent_s=0.2,
        target=target,
        target_velocity=target_velocity,
    )


def phase(sup: Supervisor) -> Phase:
    """The current phase (a call, so that type checkers do not narrow it)."""
    return sup.phase


def to_transport(sup: Supervisor) -> None:
    """APPROACH from the start, OVERTAKE near the target, TRANSPORT 5.5 m past it."""
    north = math.pi / 2
    sup.step(belief(0.0, (0.0, 0.0), north))
    sup.step(belief(1.0, (0.0, 38.0), north))
    assert phase(sup) is Phase.OVERTAKE
    sup.step(belief(2.0, (0.0, 45.5), north))
    assert phase(sup) is Phase.TRANSPORT


def fly_past_the_goal(sup: Supervisor) -> tuple[float, float]:
    """Fly the transport path, 5 m to its left at 1 m/s, on along the final leg's extension
    until a path is planned anew (a miss); the last barycenter [m]."""
    gs = sup.state.guided
    assert gs.planned is not None
    path: Path = gs.planned.path
    t, s = 3.0, 0.0
    bary = path.point(0.0)
    while s <= path.length + 10.0:
        q, h = path.point(s), path.heading(s)
        if s > path.length:  # on along the final leg's extension
            q = (q[0] + (s - path.length) * math.cos(h), q[1] + (s - path.length) * math.sin(h))
        bary = (q[0] - 5.0 * math.sin(h), q[1] + 5.0 * math.cos(h))
        sup.step(belief(t, bary, h, peer_phase=Phase.TRANSPORT))
        if len(gs.records) > 2:
            break
        t, s = t + 2.0, s + 2.0
    return bary


def _steering_offset(sup: Supervisor, path: Path, arcs: tuple[float, ...], t: float) -> float:
    """Walk the formation along ``path`` at arc lengths ``arcs`` [m], one tick each, with the
    towed object 4 m behind and 2 m to the left; the barycenter reference's offset to the
    left of the last position [m] (negative: steered right, to bring the object on line)."""
    for s in arcs:
        q, h = path.point(s), path.heading(s)
        behind = (q[0] - 4.0 * math.cos(h), q[1] - 4.0 * math.sin(h))
        left = (-math.sin(h), math.cos(h))
        obj = (behind[0] + 2.0 * left[0], behind[1] + 2.0 * left[1])
        plan = sup.step(belief(t, q, h, peer_phase=Phase.TRANSPORT, target=obj))
        t += 1.0
    bary = next(x for x in plan.tasks if isinstance(x, BarycenterTask))
    return (float(bary.desired[0]) - q[0]) * left[0] + (float(bary.desired[1]) - q[1]) * left[1]


def test_planned_approach_follows_a_path_that_starts_at_the_formation() -> None:
    """APPROACH: the barycenter task tracks the path's closest point with the path's velocity."""
    sup = Supervisor(role="port", goal=GOAL, guidance=PLANNED)
    plan = sup.step(belief(0.0, (0.0, 0.0), math.pi / 2))
    rec = sup.state.guided.records[0]
    assert rec.phase is Phase.APPROACH
    assert not rec.replan
    assert rec.start[:2] == pytest.approx((0.0, 0.0), abs=0.5)  # the shared (rounded) pose
    assert rec.goal == pytest.approx(TARGET, abs=1e-6)
    bary = next(t for t in plan.tasks if isinstance(t, BarycenterTask))
    orient = next(t for t in plan.tasks if isinstance(t, OrientationTask))
    ref = sup.state.guided.reference
    assert ref is not None
    assert tuple(bary.desired) == pytest.approx(ref.point)
    assert tuple(bary.desired_rate) == pytest.approx(ref.velocity)
    assert math.hypot(*ref.velocity) > 0.0
    assert float(orient.desired[0]) == pytest.approx(ref.orientation)


def test_a_miss_at_the_goal_replans_instead_of_a_new_pass() -> None:
    """Flying the transport path to its end 5 m off the goal plans a new path; no new pass."""
    sup = Supervisor(role="port", goal=GOAL, guidance=PLANNED)
    to_transport(sup)
    gs = sup.state.guided
    rec = gs.records[-1]
    assert rec.phase is Phase.TRANSPORT
    assert gs.planned is not None
    bary = fly_past_the_goal(sup)
    replans = gs.replans
    assert len(replans) == 1
    assert "passed the goal" in replans[0].reason
    assert phase(sup) is Phase.TRANSPORT
    assert sup.attempt == 0  # not a new pass (a new attempt)
    assert not any(ph is Phase.OVERTAKE and t > 2.0 for t, ph, _ in sup.transitions)
    assert replans[0].start[:2] == pytest.approx(bary, abs=0.75)
    # the loop back turns at the miss radius, tighter than the towing radius
    assert replans[0].reason.startswith(MISS_REASON)
    assert gs.planned is not None
    c = PLANNED.config
    assert c.miss_turning_radius_m < c.turning_radius_m
    assert gs.planned.path.max_curvature == pytest.approx(1.0 / c.miss_turning_radius_m)
    # by default a shortened leg may be taken (miss_full_leg and the leg rule
    # off), though the loop turns through more than a right angle
    assert not c.miss_full_leg
    assert c.short_leg_max_turn_rad is None
    assert gs.planned.final_leg.length < c.final_leg_m
    assert last_turn(gs.planned) > math.pi / 2


def test_with_miss_full_leg_the_replan_after_a_miss_keeps_the_full_leg() -> None:
    """The same miss as above with miss_full_leg: the loop back ends on a full final leg."""
    cfg = dataclasses.replace(PLANNED.config, miss_full_leg=True)
    sup = Supervisor(role="port", goal=GOAL, guidance=dataclasses.replace(PLANNED, config=cfg))
    to_transport(sup)
    gs = sup.state.guided
    assert gs.planned is not None
    fly_past_the_goal(sup)
    assert len(gs.replans) == 1
    assert gs.replans[0].reason.startswith(MISS_REASON)
    assert gs.planned.final_leg.length == pytest.approx(cfg.final_leg_m)


@pytest.mark.parametrize("on_miss", [False, True])
def test_the_leg_rule_on_the_loop_back_after_a_miss(on_miss: bool) -> None:
    """The same miss with the leg rule at pi/2: the loop back (a large turn) keeps the full leg
    only with short_leg_rule_on_miss; without it the loop chooses its leg as before."""
    cfg = dataclasses.replace(
        PLANNED.config, short_leg_max_turn_rad=math.pi / 2, short_leg_rule_on_miss=on_miss
    )
    sup = Supervisor(role="port", goal=GOAL, guidance=dataclasses.replace(PLANNED, config=cfg))
    to_transport(sup)
    gs = sup.state.guided
    assert gs.planned is not None
    fly_past_the_goal(sup)
    assert len(gs.replans) == 1
    assert gs.replans[0].reason.startswith(MISS_REASON)
    assert last_turn(gs.planned) > math.pi / 2
    if on_miss:
        assert gs.planned.final_leg.length == pytest.approx(cfg.final_leg_m)
    else:
        assert gs.planned.final_leg.length < cfg.final_leg_m


def test_the_loop_back_after_a_miss_is_shorter_at_the_miss_radius() -> None:
    """Just past the goal on the final leg: the miss radius turns back on a shorter loop."""
    start = Pose(0.0, 8.0, math.pi / 2)  # 8 m past the goal, heading on along the leg
    goal, c = (0.0, 0.0), PLANNED.config
    at_miss = dataclasses.replace(c, turning_radius_m=c.miss_turning_radius_m)
    tight = plan_transport(GuidanceSetup(mode="planned", config=at_miss), start, goal, goal, 5.0)
    loop = plan_transport(PLANNED, start, goal, goal, 5.0)
    assert tight.path.length < loop.path.length - 20.0


def test_off_the_path_replans() -> None:
    """A barycenter more than replan_cross_track_m off the path gets a new path from there."""
    sup = Supervisor(role="port", goal=GOAL, guidance=PLANNED)
    sup.step(belief(0.0, (0.0, 0.0), math.pi / 2))
    sup.step(belief(1.0, (-12.0, 3.0), math.pi / 2))
    replans = sup.state.guided.replans
    assert len(replans) == 1
    assert replans[0].reason.startswith("off the path")
    assert replans[0].start[:2] == pytest.approx((-12.0, 3.0), abs=0.75)


def test_both_vessels_plan_the_same_paths() -> None:
    """Port and starboard, with peer reports 0.3 m off, plan paths that agree within 0.5 m."""
    sups = {r: Supervisor(role=r, goal=GOAL, guidance=PLANNED) for r in ("port", "starboard")}
    north = math.pi / 2
    steps = [(0.0, (0.0, 0.0)), (1.0, (0.0, 38.0)), (2.0, (0.0, 45.5)), (3.0, (0.0, 46.0))]
    for t, bary in steps:
        for role, sup in sups.items():
            sup.step(belief(t, bary, north, role, peer_offset=(0.3, -0.2)))
    port, stbd = (sups[r].state.guided.records for r in ("port", "starboard"))
    assert [r.phase for r in port] == [Phase.APPROACH, Phase.TRANSPORT]
    assert [r.phase for r in stbd] == [r.phase for r in port]
    for a, b in zip(port, stbd, strict=True):
        assert math.dist(a.start[:2], b.start[:2]) < 0.5
        assert math.dist(a.goal, b.goal) < 0.5
        assert a.heading == pytest.approx(b.heading, abs=0.05)
        assert a.length == pytest.approx(b.length, abs=1.0)


def test_point_guidance_plans_nothing() -> None:
    """The default (point) guidance records no path and aims at the target."""
    sup = Supervisor(role="port", goal=GOAL)
    plan = sup.step(belief(0.0, (0.0, 0.0), math.pi / 2))
    assert sup.state.guided.records == []
    assert plan.barycenter_goal == TARGET


#: Planned guidance without the governor, the object's drift fed forward at once.
NO_RAMP = GuidanceSetup(
    mode="planned", config=GuidanceConfig(reference_governor=False, drift_ramp_s=0.0)
)


def test_the_approach_path_moves_with_the_object() -> None:
    """The object drifted 3 m east: the desired barycenter moves 3 m east, its rate by the drift."""
    still = Supervisor(role="port", goal=GOAL, guidance=NO_RAMP, caging=True)
    drifted = Supervisor(role="port", goal=GOAL, guidance=NO_RAMP, caging=True)
    north = math.pi / 2
    for sup in (still, drifted):
        sup.step(belief(0.0, (0.0, 0.0), north))
    moved = (TARGET[0] + 3.0, TARGET[1])
    a = still.step(belief(1.0, (0.0, 1.0), north))
    # the formation 3 m east too: in the object's frame the same place
    b = drifted.step(belief(1.0, (3.0, 1.0), north, target=moved, target_velocity=(0.1, 0.0)))
    ta = next(t for t in a.tasks if isinstance(t, BarycenterTask))
    tb = next(t for t in b.tasks if isinstance(t, BarycenterTask))
    assert float(tb.desired[0] - ta.desired[0]) == pytest.approx(3.0, abs=1e-9)
    assert float(tb.desired[1] - ta.desired[1]) == pytest.approx(0.0, abs=1e-9)
    assert float(tb.desired_rate[0] - ta.desired_rate[0]) == pytest.approx(0.1, abs=1e-9)
    assert len(drifted.state.guided.records) == 1  # the same path, not a new plan


@pytest.mark.parametrize(("t", "weight"), [(1.0, 1.0 / 15.0), (7.5, 0.5), (15.0, 1.0), (40.0, 1.0)])
def test_the_objects_drift_is_ramped_in_from_the_attempts_start(t: float, weight: float) -> None:
    """The tracker's velocity is fed forward at (t - start) / drift_ramp_s of it, then whole."""
    cfg = GuidanceConfig(reference_governor=False, drift_ramp_s=15.0)
    rates = []
    for velocity in ((0.0, 0.0), (0.3, -0.2)):
        sup = Supervisor(
            role="port", goal=GOAL, guidance=GuidanceSetup(mode="planned", config=cfg), caging=True
        )
        sup.step(belief(0.0, (0.0, 0.0), math.pi / 2))
        plan = sup.step(belief(t, (0.0, 1.0), math.pi / 2, target_velocity=velocity))
        assert phase(sup) is Phase.APPROACH
        bary = next(x for x in plan.tasks if isinstance(x, BarycenterTask))
        rates.append((float(bary.desired_rate[0]), float(bary.desired_rate[1])))
    assert rates[1][0] - rates[0][0] == pytest.approx(0.3 * weight, abs=1e-9)
    assert rates[1][1] - rates[0][1] == pytest.approx(-0.2 * weight, abs=1e-9)


def test_the_desired_barycenter_leads_the_closest_point_by_at_most_max_lead() -> None:
    """A formation that does not move: the desired point runs ahead along the path, max_lead_m."""
    sup = Supervisor(role="port", goal=GOAL, guidance=UNGOVERNED)
    north = math.pi / 2
    for t in range(20):
        plan = sup.step(belief(float(t), (0.0, 0.0), north))
    ref = sup.state.guided.reference
    assert ref is not None
    bary = next(t for t in plan.tasks if isinstance(t, BarycenterTask))
    lead = math.dist((float(bary.desired[0]), float(bary.desired[1])), ref.point)
    assert lead == pytest.approx(UNGOVERNED.config.max_lead_m, abs=0.2)


def test_on_the_goal_leg_the_object_is_steered_onto_the_line() -> None:
    """An object 2 m left of the barycenter on the final leg shifts the desired point 2 m right."""
    sup = Supervisor(role="port", goal=GOAL, guidance=PLANNED, caging=True)
    north = math.pi / 2
    sup.step(belief(0.0, (0.0, 0.0), north))
    sup.step(belief(1.0, (0.0, 38.0), north))
    t = 2.0
    while phase(sup) is not Phase.TRANSPORT and t < 10.0:  # the object caged 5.5 m behind
        sup.step(belief(t, (0.0, 45.5), north, target=(0.0, 40.0)))
        t += 1.0
    assert phase(sup) is Phase.TRANSPORT
    gs = sup.state.guided
    assert gs.planned is not None
    path: Path = gs.planned.path
    s_leg = path.length - 0.5 * gs.planned.final_leg.length
    # walk the follower on to the leg
    off = _steering_offset(sup, path, (s_leg - 20.0, s_leg - 10.0, s_leg, s_leg), t)
    assert off == pytest.approx(-2.0, abs=0.3)


def test_the_transport_leg_avoids_a_loop_against_the_current() -> None:
    """A current flowing back towards the start would need a loop; a shorter leg is taken.

    Along its chosen heading the path ends the tow depth past the goal.
    """
    g = GuidanceSetup(mode="planned", current=(0.0, -0.1))  # the current flows south
    start = Pose(0.0, 0.0, math.pi / 2)  # facing north, the goal 40 m ahead
    pp = plan_transport(g, start, (0.0, -5.0), (0.0, 40.0), 5.0)
    assert abs(pp.approach_heading - math.pi / 2) < math.pi / 2  # not the current's (south)
    end = pp.path.point(pp.path.length)
    h = pp.approach_heading
    assert end == pytest.approx((5.0 * math.cos(h), 40.0 + 5.0 * math.sin(h)), abs=1e-6)
    assert pp.path.length < 60.0
    along = GuidanceSetup(mode="planned", current=(0.0, 0.1))  # the current flows north
    assert plan_transport(along, start, (0.0, -5.0), (0.0, 40.0), 5.0).approach_heading == (
        pytest.approx(math.pi / 2)
    )


def test_the_approach_path_turns_at_the_approach_radius() -> None:
    """No object in tow yet: the approach path turns at approach_turning_radius_m, no tighter.

    Turning round to an object behind the formation is shorter than at the towing radius.
    """
    start = Pose(0.0, 0.0, math.pi / 2)  # facing north, the object 30 m behind
    obj, goal = (0.0, -30.0), (0.0, -80.0)
    pp = plan_approach(PLANNED, start, obj, goal)
    c = PLANNED.config
    assert c.approach_turning_radius_m < c.turning_radius_m
    assert pp.path.max_curvature == pytest.approx(1.0 / c.approach_turning_radius_m)
    towing = GuidanceSetup(
        mode="planned",
        config=dataclasses.replace(c, approach_turning_radius_m=c.turning_radius_m),
    )
    assert pp.path.length < plan_approach(towing, start, obj, goal).path.length - 10.0


def test_a_goal_close_ahead_shortens_the_final_leg_instead_of_looping() -> None:
    """A full final leg would start behind the formation (a loop); a shorter one is taken.

    A goal far ahead keeps the full leg.
    """
    g = GuidanceSetup(mode="planned")
    leg = g.config.final_leg_m
    start = Pose(0.0, 0.0, math.pi / 2)  # facing north
    near = plan_transport(g, start, (0.0, -5.0), (0.0, 20.0), 5.0)
    assert near.final_leg.length < leg
    assert near.path.length < 30.0  # straight on, no loop
    assert near.path.max_curvature <= g.config.curvature_max + 1e-12
    far = plan_transport(g, start, (0.0, -5.0), (0.0, 120.0), 5.0)
    assert far.final_leg.length == pytest.approx(leg)
    # only the full leg allowed (after a miss): the loop is flown
    full = plan_transport(g, start, (0.0, -5.0), (0.0, 20.0), 5.0, leg_fractions=(1.0,))
    assert full.final_leg.length == pytest.approx(leg)
    assert full.path.length > near.path.length + 30.0


@pytest.mark.parametrize(("lead_m", "expected"), [(0.0, 0.0), (60.0, -2.0)])
def test_object_steering_starts_object_steering_lead_m_before_the_leg(
    lead_m: float, expected: float
) -> None:
    """Before the final leg the object is steered only with a lead: 2 m left -> 2 m right."""
    g = GuidanceSetup(
        mode="planned",
        config=dataclasses.replace(PLANNED.config, object_steering_lead_m=lead_m),
    )
    sup, t = _caged_transport(g)
    gs = sup.state.guided
    assert gs.planned is not None
    path: Path = gs.planned.path
    s_before = path.length - gs.planned.final_leg.length - 2.0
    assert s_before > g.config.lookahead_m + 5.0
    off = _steering_offset(sup, path, (s_before - 10.0, s_before - 5.0, s_before, s_before), t)
    assert off == pytest.approx(expected, abs=0.5)


def test_the_governed_references_ask_no_boat_for_more_than_boat_speed() -> None:
    """A formation at rest, the desired point max_lead_m ahead and a turn asked for: scaled
    (on the approach, to approach_boat_speed_mps)."""
    sup = Supervisor(role="port", goal=GOAL, guidance=PLANNED)
    east = 0.0  # facing away from the path's start heading (north): the orientation error is large
    for t in range(20):
        plan = sup.step(belief(float(t), (0.0, 0.0), east if t else math.pi / 2))
    bary = next(x for x in plan.tasks if isinstance(x, BarycenterTask))
    orient = next(x for x in plan.tasks if isinstance(x, OrientationTask))
    k_bary = (0.0, 0.0)
    vb = [
        float(bary.desired_rate[i]) + float(bary.gain[i][i]) * (float(bary.desired[i]) - k_bary[i])
        for i in range(2)
    ]
    err = math.remainder(float(orient.desired[0]) - east, 2 * math.pi)
    omega = float(orient.desired_rate[0]) + float(orient.gain[0][0]) * err
    assert omega != 0.0
    d = (0.0, -10.0)  # starboard - port, facing east
    hx, hy = -0.5 * omega * d[1], 0.5 * omega * d[0]
    for sign in (1.0, -1.0):
        speed = math.hypot(vb[0] + sign * hx, vb[1] + sign * hy)
        assert speed <= PLANNED.config.approach_boat_speed_mps + 1e-9
    assert math.hypot(*vb) > 0.1  # still asked to move


def test_the_turn_rate_feed_forward_follows_the_speed_made_along_the_path() -> None:
    """On an arc the orientation's rate is kappa times the barycenter's speed along the tangent."""
    path = Path.chain(Pose(0.0, 0.0, math.pi / 2), [(1.0 / 20.0, 60.0)])
    rates = []
    for speed in (0.0, 0.5):
        sup = Supervisor(role="port", goal=GOAL, guidance=UNGOVERNED)
        sup.step(belief(0.0, (0.0, 0.0), math.pi / 2))
        sup.state.guided.follower = LosFollower(path, 8.0, SpeedProfile(1.0, 0.2, 12.0))
        b = belief(1.0, (0.0, 0.0), math.pi / 2)
        v = (0.0, speed)
        b = dataclasses.replace(
            b,
            own=dataclasses.replace(b.own, velocity=v),
            peer=dataclasses.replace(b.peer, velocity=v) if b.peer is not None else None,
        )
        plan = sup.step(b)
        orient = next(x for x in plan.tasks if isinstance(x, OrientationTask))
        rates.append(float(orient.desired_rate[0]))
    assert rates[0] == pytest.approx(0.0, abs=1e-12)
    assert rates[1] == pytest.approx(0.5 / 20.0, rel=1e-6)


def test_a_formation_facing_the_goal_gets_a_straight_path_against_the_current() -> None:
    """The goal ahead, slightly off the headings stepped from the current's: straight on.

    The current flows back towards the formation; every heading on the steps from the
    current's needs an S-bend or a loop, the bearing start -> goal none.
    """
    downstream = dataclasses.replace(GuidanceConfig(), final_leg_upstream_mps=None)
    g = GuidanceSetup(mode="planned", config=downstream, current=(-0.1, -0.03))
    bearing = math.atan2(45.0, 7.0)
    start = Pose(0.0, 0.0, bearing)
    pp = plan_transport(g, start, (0.0, -5.0), (7.0, 45.0), 5.0)
    assert pp.approach_heading == pytest.approx(bearing)
    assert pp.path.max_curvature == pytest.approx(0.0, abs=1e-12)  # one straight line
    assert pp.path.length == pytest.approx(math.hypot(7.0, 45.0) + 5.0, abs=1e-6)


def test_the_final_leg_follows_the_objects_drift_when_asked() -> None:
    """Current east, the object's drift (wind-blown) north: by default the final leg is the
    current's; with final_leg_follows_drift, the drift's; without a drift, the current's
    (the goal is north-east of a formation facing north-east: both headings are close)."""
    start = Pose(0.0, 0.0, math.pi / 4)
    cur, drift = (0.1, 0.0), (0.0, 0.25)
    downstream = dataclasses.replace(GuidanceConfig(), final_leg_upstream_mps=None)
    on = dataclasses.replace(downstream, final_leg_follows_drift=True)
    base = GuidanceSetup(mode="planned", config=downstream, current=cur, drift=drift)
    assert base.final_leg_drift == cur
    follow = GuidanceSetup(mode="planned", config=on, current=cur, drift=drift)
    assert follow.final_leg_drift == drift
    assert GuidanceSetup(mode="planned", config=on, current=cur).final_leg_drift == cur
    goal = (40.0, 40.0)
    east = plan_transport(base, start, (0.0, -5.0), goal, 5.0).approach_heading
    north = plan_transport(follow, start, (0.0, -5.0), goal, 5.0).approach_heading
    # the planner may give up a step or two of heading for a shorter path
    assert abs(east) <= math.pi / 6 + 1e-9
    assert abs(north - math.pi / 2) <= math.pi / 6 + 1e-9


def test_an_approach_plan_is_shared_by_the_same_inputs_at_the_same_tick() -> None:
    """The second vessel's request (the same time and inputs) takes the first one's plan,
    which equals a plan searched from empty planner caches; another time, start or
    object searches anew; a failed request is not remembered."""
    from hqp_caging.guidance import planner
    from hqp_caging.mission.supervisor import guided

    start, obj, goal = Pose(0.0, 0.0, 1.5), (8.0, 40.0), (40.0, 75.0)
    guided._APPROACH_PLANS.clear()
    first = guided._shared_approach(3.0, PLANNED, start, obj, goal)
    assert guided._shared_approach(3.0, PLANNED, start, obj, goal) is first
    for cache in (planner._GRAPHS, planner._STATIC, planner._DIRECT):
        cache.clear()
    fresh = plan_approach(PLANNED, start, obj, goal)
    assert fresh.path.segments == first.path.segments
    assert fresh.approach_heading == first.approach_heading
    assert guided._shared_approach(4.0, PLANNED, start, obj, goal) is not first
    other = guided._shared_approach(3.0, PLANNED, Pose(1.0, 0.0, 1.5), obj, goal)
    assert other.path.segments != first.path.segments
    blocked = GuidanceSetup(mode="planned", obstacles=(Circle(8.0, 40.0, 30.0),))
    size = len(guided._APPROACH_PLANS)
    with pytest.raises(GuidanceError):
        guided._shared_approach(3.0, blocked, start, obj, goal)
    assert len(guided._APPROACH_PLANS) == size


def _caged_transport(g: GuidanceSetup) -> tuple[Supervisor, float]:
    """A supervisor in TRANSPORT with the object caged 5.5 m behind; the next tick's time."""
    sup = Supervisor(role="port", goal=GOAL, guidance=g, caging=True)
    north = math.pi / 2
    sup.step(belief(0.0, (0.0, 0.0), north))
    sup.step(belief(1.0, (0.0, 38.0), north))
    t = 2.0
    while phase(sup) is not Phase.TRANSPORT and t < 10.0:
        sup.step(belief(t, (0.0, 45.5), north, target=(0.0, 40.0)))
        t += 1.0
    assert phase(sup) is Phase.TRANSPORT
    return sup, t


@pytest.mark.parametrize(("crab", "side"), [(0.0, 0.0), (0.6, 1.0)])
def test_with_a_crab_limit_the_formation_faces_into_the_drift_on_the_final_leg(
    crab: float, side: float
) -> None:
    """The object's free drift to the right of the final leg turns the orientation reference left.

    Off (the default) the reference stays on the leg's tangent.
    """
    probe, _ = _caged_transport(PLANNED)
    assert probe.state.guided.planned is not None
    h = probe.state.guided.planned.approach_heading
    right = (math.sin(h), -math.cos(h))
    cfg = dataclasses.replace(
        PLANNED.config, final_leg_crab_max_rad=crab, final_leg_upstream_mps=None
    )  # the leg follows the current (the upstream rule would turn it into the drift)
    g = dataclasses.replace(PLANNED, config=cfg, drift=(0.2 * right[0], 0.2 * right[1]))
    sup, t = _caged_transport(g)
    gs = sup.state.guided
    assert gs.planned is not None
    assert gs.planned.approach_heading == pytest.approx(h)  # the drift does not move the leg
    path: Path = gs.planned.path
    s_leg = path.length - 0.5 * gs.planned.final_leg.length
    for s in (s_leg - 20.0, s_leg - 10.0, s_leg, s_leg):
        q = path.point(s)
        behind = (q[0] - 4.0 * math.cos(h), q[1] - 4.0 * math.sin(h))
        plan = sup.step(belief(t, q, h, peer_phase=Phase.TRANSPORT, target=behind))
        t += 1.0
    task = next(x for x in plan.tasks if isinstance(x, OrientationTask))
    lean = math.remainder(float(task.desired[0]) - h, 2 * math.pi)
    lead = sup.setup.config.orientation_lead_rad
    assert lean == pytest.approx(side * lead, abs=1e-6)  # led towards the crab, lead-limited


def _distance_bound(plan_tasks: tuple[object, ...]) -> float:
    task = next(x for x in plan_tasks if isinstance(x, DistanceTask))
    return float(task.bound)


def test_the_transport_tows_at_the_transport_distance_bound() -> None:
    """APPROACH and OVERTAKE keep the paper's distance bound; TRANSPORT the closer one."""
    sup = Supervisor(role="port", goal=GOAL, guidance=PLANNED)
    north = math.pi / 2
    approach = sup.step(belief(0.0, (0.0, 0.0), north))
    overtake = sup.step(belief(1.0, (0.0, 38.0), north))
    assert phase(sup) is Phase.OVERTAKE
    transport = sup.step(belief(2.0, (0.0, 45.5), north))
    assert phase(sup) is Phase.TRANSPORT
    paper = sup.config.distance_bound_m
    close = PLANNED.config.transport_distance_m
    assert close is not None and close < paper
    assert _distance_bound(approach.tasks) == paper
    assert _distance_bound(overtake.tasks) == paper
    assert _distance_bound(transport.tasks) == close


@pytest.mark.parametrize("close", [None, 30.0])
def test_without_a_closer_transport_bound_the_transport_keeps_the_papers(
    close: float | None,
) -> None:
    """None, or a bound above the supervisor's, leaves ``distance_bound_m`` in TRANSPORT."""
    g = GuidanceSetup(mode="planned", config=GuidanceConfig(transport_distance_m=close))
    sup = Supervisor(role="port", goal=GOAL, guidance=g)
    north = math.pi / 2
    sup.step(belief(0.0, (0.0, 0.0), north))
    sup.step(belief(1.0, (0.0, 38.0), north))
    transport = sup.step(belief(2.0, (0.0, 45.5), north))
    assert phase(sup) is Phase.TRANSPORT
    assert _distance_bound(transport.tasks) == sup.config.distance_bound_m


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_a_transport_distance_bound_that_is_not_a_length_names_the_field(bad: float) -> None:
    with pytest.raises(ConfigError, match=r"guidance\.transport_distance_m"):
        GuidanceConfig(transport_distance_m=bad)
