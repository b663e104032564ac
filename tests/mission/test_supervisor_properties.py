"""Invariants of the supervisor on random worlds (hypothesis).

A world is a sequence of snapshots (vessel positions and headings, target,
peer report, link silence), each held for a few ticks so that the counted
judgements (crossing, capture, loss, dwell) can fire.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from hqp_caging.interfaces.phase import MISSION_ORDER, MOVING_PHASES, Phase
from hqp_caging.mission.supervisor import Belief, Supervisor, VesselInfo

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
_HELD_BY_SILENCE = frozenset(Phase) - {Phase.INIT, Phase.DONE, Phase.HOLD}


@dataclass(frozen=True)
class Snapshot:
    """One state of the world, held for ``ticks`` ticks ``dt`` [s] apart."""

    port: tuple[float, float]
    starboard: tuple[float, float]
    headings: tuple[float, float]
    target: tuple[float, float]
    target_velocity: tuple[float, float]
    silent_s: float
    ready: tuple[bool, bool]
    peer_phase: Phase
    peer_attempt: int
    peer_age_s: float
    dt: float
    ticks: int


coord = st.floats(-30.0, 90.0)
angle = st.floats(-math.pi, math.pi)
mostly_true = st.sampled_from([True, True, True, False])


@st.composite
def snapshots(draw: st.DrawFn, goal: tuple[float, float]) -> Snapshot:
    """A snapshot: a formation around the target (which may be near the goal), or two
    arbitrary positions."""
    if draw(st.booleans()):  # near the start: capture, overtake
        target = (draw(st.floats(-5.0, 5.0)), draw(st.floats(25.0, 35.0)))
    else:  # near the goal: transport, release, new pass
        target = (goal[0] + draw(st.floats(-6.0, 6.0)), goal[1] + draw(st.floats(-6.0, 6.0)))
    if draw(st.booleans()):  # a formation around the target
        bary = (target[0] + draw(st.floats(-12.0, 12.0)), target[1] + draw(st.floats(-12.0, 12.0)))
        advance = draw(angle)
        half = 0.5 * draw(st.floats(0.0, 20.0))
        ex, ey = math.cos(advance - math.pi / 2), math.sin(advance - math.pi / 2)
        port = (bary[0] - half * ex, bary[1] - half * ey)
        starboard = (bary[0] + half * ex, bary[1] + half * ey)
        flip = draw(st.sampled_from([0.0, 0.0, 0.0, math.pi]))  # sometimes crossed
        headings = (advance + flip, advance + flip)
    else:
        port = (draw(coord), draw(coord))
        starboard = (draw(coord), draw(coord))
        headings = (draw(angle), draw(angle))
    return Snapshot(
        port=port,
        starboard=starboard,
        headings=headings,
        target=target,
        target_velocity=(draw(st.floats(-0.6, 0.6)), draw(st.floats(-0.6, 0.6))),
        silent_s=draw(st.sampled_from([0.1, 0.1, 0.1, 0.5, 8.0])),
        ready=(draw(mostly_true), draw(mostly_true)),
        peer_phase=draw(st.sampled_from(list(Phase))),
        peer_attempt=draw(st.integers(0, 3)),
        peer_age_s=draw(st.sampled_from([0.0, 0.0, 0.4, 3.0])),
        dt=draw(st.sampled_from([0.5, 1.0, 1.0, 1.0, 25.0])),
        ticks=draw(st.integers(1, 12)),
    )


@dataclass(frozen=True)
class World:
    """A goal, with or without rope and object, and the snapshots of a mission."""

    goal: tuple[float, float]
    caging: bool
    snapshots: list[Snapshot]


@st.composite
def worlds(draw: st.DrawFn) -> World:
    """A world."""
    goal = (draw(st.floats(-30.0, 30.0)), draw(st.floats(40.0, 80.0)))
    snaps = draw(st.lists(snapshots(goal), min_size=1, max_size=25))
    return World(goal, draw(st.booleans()), snaps)


def belief_of(
    s: Snapshot, t: float, role: str, peer_phase: Phase, peer_attempt: int, peer_age: float
) -> Belief:
    """The belief of vessel ``role`` in snapshot ``s`` at ``t`` [s]."""
    port = VesselInfo(s.port, (0.0, 0.0), s.headings[0], ready=s.ready[0])
    starboard = VesselInfo(s.starboard, (0.3, -0.2), s.headings[1], ready=s.ready[1])
    own, peer = (port, starboard) if role == "port" else (starboard, port)
    peer = dataclasses.replace(peer, phase=peer_phase, attempt=peer_attempt, age_s=peer_age)
    return Belief(
        t=t,
        own=own,
        peer=peer,
        peer_silent_s=s.silent_s,
        target=s.target,
        target_velocity=s.target_velocity,
    )


def beliefs(world: World) -> list[Belief]:
    """The port vessel's beliefs over ``world``, the peer reporting the snapshot's phase."""
    out, t = [], 0.0
    for s in world.snapshots:
        for _ in range(s.ticks):
            out.append(belief_of(s, t, "port", s.peer_phase, s.peer_attempt, s.peer_age_s))
            t += s.dt
    return out


def check_switch(
    a: Phase, b: Phase, attempt_rose: bool, interrupted: list[Phase], reason: str
) -> None:
    """One switch a -> b is allowed (see the test's docstring); ``interrupted`` is the stack
    of phases EMERGENCY and HOLD will resume."""
    if b is Phase.HOLD:
        assert a in _HELD_BY_SILENCE, (a, b, reason)
        interrupted.append(a)
    elif a in (Phase.EMERGENCY, Phase.HOLD):
        assert interrupted, (a, b, reason)
        assert b is interrupted.pop(), (a, b, reason)
    elif b is Phase.EMERGENCY:
        assert a in MOVING_PHASES, (a, b, reason)
        interrupted.append(a)
    else:
        assert a in MISSION_ORDER and b in MISSION_ORDER, (a, b, reason)
        forward = MISSION_ORDER.index(b) > MISSION_ORDER.index(a)
        assert forward or attempt_rose, (a, b, reason)


@SETTINGS
@given(world=worlds())
def test_phases_move_forward_except_through_emergency_hold_and_new_attempts(world: World) -> None:
    """Phases move forward along the mission order but for the interrupts and new attempts.

    Every switch a -> b is one of:

    * forward along MISSION_ORDER (b later than a; phases may be skipped when
      the peer reports a later one);
    * back along MISSION_ORDER, or to the same phase, only at a tick where the
      capture attempt increased: a recapture (TRANSPORT -> APPROACH), a retry
      (OVERTAKE -> APPROACH), a new pass (TRANSPORT -> OVERTAKE), or following
      a peer that reports a later attempt;
    * into EMERGENCY from a moving phase (APPROACH, OVERTAKE, TRANSPORT);
    * into HOLD from any phase but INIT, DONE and HOLD (EMERGENCY included);
    * out of EMERGENCY or HOLD, back into the phase it interrupted (HOLD
      inside EMERGENCY resumes EMERGENCY, which then resumes its phase).

    The attempt never decreases.
    """
    sup = Supervisor(role="port", goal=world.goal, caging=world.caging)
    interrupted: list[Phase] = []
    for b in beliefs(world):
        before, attempt, n = sup.phase, sup.attempt, len(sup.transitions)
        sup.step(b)
        assert sup.attempt >= attempt
        for _, phase, reason in sup.transitions[n:]:
            check_switch(before, phase, sup.attempt > attempt, interrupted, reason)
            before = phase
        assert before is sup.phase


@SETTINGS
@given(world=worlds())
def test_both_vessels_fed_the_same_world_switch_at_the_same_tick(world: World) -> None:
    """Port and starboard supervisors fed the same world over a perfect link (each sees
    the other's current phase and attempt, no delay) are in the same phase and attempt
    after every tick and record the same switches, at the same times, for the same
    reasons."""
    port = Supervisor(role="port", goal=world.goal, caging=world.caging)
    stbd = Supervisor(role="starboard", goal=world.goal, caging=world.caging)
    t = 0.0
    for s in world.snapshots:
        for _ in range(s.ticks):
            bp = belief_of(s, t, "port", stbd.phase, stbd.attempt, 0.0)
            bs = belief_of(s, t, "starboard", port.phase, port.attempt, 0.0)
            port.step(bp)
            stbd.step(bs)
            assert (port.phase, port.attempt) == (stbd.phase, stbd.attempt)
            t += s.dt
    assert port.transitions == stbd.transitions


#: Where a non-finite number can sit in a belief.
FIELDS = (
    "t",
    "own.position",
    "own.velocity",
    "own.heading",
    "own.age_s",
    "peer.position",
    "peer.velocity",
    "peer.heading",
    "peer.age_s",
    "peer_silent_s",
    "target",
    "target_velocity",
)


def corrupt(b: Belief, where: str, value: float, index: int) -> Belief:
    """``b`` with ``value`` at ``where`` (component ``index`` of a pair)."""

    def put(old: object) -> Any:
        if isinstance(old, tuple):
            return tuple(value if i == index else x for i, x in enumerate(old))
        return value

    head, _, tail = where.partition(".")
    if not tail:
        return dataclasses.replace(b, **{head: put(getattr(b, head))})
    info = getattr(b, head)
    assert info is not None
    return dataclasses.replace(
        b, **{head: dataclasses.replace(info, **{tail: put(getattr(info, tail))})}
    )


@SETTINGS
@given(
    world=worlds(),
    where=st.sampled_from(FIELDS),
    value=st.sampled_from([math.nan, math.inf, -math.inf]),
    index=st.integers(0, 1),
    cut=st.integers(0, 400),
)
def test_a_belief_with_a_non_finite_number_gives_a_stop_and_changes_no_phase(
    world: World,
    where: str,
    value: float,
    index: int,
    cut: int,
) -> None:
    """After any history, a belief with NaN or an infinity anywhere (but an infinite
    silence, which means no message yet) does not raise: the plan is a stop with no
    tasks, naming the field, and the phase, attempt and switches stay; the next usable
    belief is used again."""
    assume(not (where == "peer_silent_s" and value == math.inf))
    sup = Supervisor(role="port", goal=world.goal, caging=world.caging)
    history = beliefs(world)
    for b in history[: cut % (len(history) + 1)]:
        sup.step(b)
    phase, attempt, n = sup.phase, sup.attempt, len(sup.transitions)
    last = history[-1]
    plan = sup.step(corrupt(dataclasses.replace(last, t=last.t + 1.0), where, value, index))
    assert plan.override == (0.0, 0.0)
    assert plan.tasks == ()
    assert plan.phase is phase
    assert where in plan.reason
    assert (sup.phase, sup.attempt, len(sup.transitions)) == (phase, attempt, n)
    after = sup.step(dataclasses.replace(last, t=last.t + 2.0))
    assert not after.reason.startswith("belief not used")


def test_belief_check_in_one_expression_names_the_same_field() -> None:
    """Belief.invalid_field's one-expression check for the usual all-finite belief names the
    same first unusable field as the field-by-field check, for every number made NaN or
    infinite, with and without a peer, and for records that are not two numbers each."""
    import dataclasses
    import itertools

    from hqp_caging.mission.supervisor import Belief, VesselInfo

    own = VesselInfo((1.0, 2.0), (0.1, 0.2), 0.3, age_s=0.0)
    peer = VesselInfo((4.0, 5.0), (0.4, 0.5), 0.6, age_s=0.7)
    base = Belief(0.0, own, peer, 1.0, (7.0, 8.0), target_velocity=(0.01, 0.02))
    beliefs = [base, dataclasses.replace(base, peer=None)]
    for bad in (math.nan, math.inf, -math.inf):
        beliefs += [dataclasses.replace(base, t=bad), dataclasses.replace(base, peer_silent_s=bad)]
        for who, field in itertools.product(("own", "peer"), ("position", "velocity")):
            info = getattr(base, who)
            for i in range(2):
                vec = list(getattr(info, field))
                vec[i] = bad
                beliefs.append(
                    dataclasses.replace(
                        base, **{who: dataclasses.replace(info, **{field: tuple(vec)})}
                    )
                )
        for who, field in itertools.product(("own", "peer"), ("heading", "age_s")):
            info = getattr(base, who)
            beliefs.append(
                dataclasses.replace(base, **{who: dataclasses.replace(info, **{field: bad})})
            )
        beliefs += [
            dataclasses.replace(base, target=(bad, 0.0)),
            dataclasses.replace(base, target_velocity=(0.0, bad)),
        ]
    three: Any = (1.0, 2.0, math.nan)
    beliefs.append(dataclasses.replace(base, peer=dataclasses.replace(peer, position=three)))
    beliefs.append(dataclasses.replace(base, target=(1.0, 2.0, 3.0)))  # type: ignore[arg-type]
    names = [b.invalid_field() for b in beliefs]
    assert names == [b._first_invalid() for b in beliefs]
    assert names[:2] == [None, None]
    assert names[-2:] == ["peer.position", None]
    assert len({n for n in names if n is not None}) == 12
