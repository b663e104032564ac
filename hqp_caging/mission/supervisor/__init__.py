"""Per-vessel supervisor: the finite-state machine of the caging mission (paper III-A, VI).

Each vessel runs its own :class:`Supervisor` on its own belief (its estimate,
the last message from its peer, the target's last known position). At every
merger tick the supervisor decides the phase and hands the merger the task
priority list, the desired values and the hard limits of that phase
(:class:`Plan`). Phases, in mission order:

* ``INIT``: wait until this vessel's estimator has data and the peer has
  reported that it is ready too;
* ``APPROACH``: barycenter to the target, formation angle along the
  barycenter -> target direction, separation kept below the distance bound;
* ``OVERTAKE``: move along the advancing direction fixed at the switch until
  the barycenter is more than ``overtake_past_m`` past the target's initial
  position (with an active target: until the target also reports it is caged);
* ``TRANSPORT``: barycenter to the goal, no backward motion (the paper's rule;
  by default HQP keeps the no-backward bound in APPROACH and OVERTAKE too,
  see ``no_backward_phases``: it makes the formation wheel forward through
  large turns instead of reversing one boat, which fouls a rope). With an
  object, the object is steered to the goal; if it comes no closer (by
  ``transport_stall_progress_m``) for ``transport_stall_s`` while within half
  a rope length of the goal, a *new pass* starts: OVERTAKE as a new attempt,
  its run measured from the barycenter, then TRANSPORT again. TRANSPORT
  ends in RELEASE when the object (barycenter without one) is within
  ``release_radius_m`` and no longer closing on the goal, within
  ``release_radius_m + release_pass_margin_m`` once the goal has passed
  behind the formation or the object recedes from it, or after
  ``release_dwell_s`` with the object hovering near it. An object judged
  ``lost_margin_m`` out of the rope's reach (:func:`~.formation.escape_margin`)
  for ``lost_ticks`` sends both back to APPROACH (a recapture);
* ``RELEASE``: stop for ``release_hold_s`` (with an object: open the
  formation), then ``DONE``.

A vessel switches on its own thresholds *or* when its peer reports a later
phase (:func:`~hqp_caging.interfaces.phase.peer_is_ahead`), so that both
vessels switch together although they measure slightly different errors (the
paper's synchronisation rule). Two safety phases
interrupt the sequence and resume it:

* ``EMERGENCY``: the boats have crossed (the starboard vessel is on the port
  vessel's left, i.e. the rope would twist); the cross-avoidance task is
  raised above the orientation task with a stronger gain and the barycenter
  is held, until the formation is untwisted;
* ``HOLD``: no message from the peer for ``peer_timeout_s``; this vessel
  stops trying to follow the formation and holds its position (a saturated
  proportional return to the point where it lost its peer), and says so.

A belief with a non-finite number is not used: the plan is a stop and the
phase stays.

==================  ==========================================================
``belief``          :class:`Belief` in, :class:`Plan` out, :class:`VesselInfo`
``setup``           :class:`SupervisorSetup`: role, goal, thresholds, gains,
                    limits, rope (fixed for a mission)
``state``           :class:`SupervisorState`: phase, attempt, timers, counts
``formation``       the formation at a tick (:class:`Tick`) and the geometric
                    judgements (inside the U, out of reach, crossed)
``plans``           what the phases' plans share: limits, safety tasks, steering
``phases``          one handler per phase (own thresholds, entry actions, plan)
``machine``         :class:`Supervisor`: the shared checks, then the handler
==================  ==========================================================
"""

from hqp_caging.interfaces.phase import Phase
from hqp_caging.mission.supervisor.belief import Belief, Plan, VesselInfo
from hqp_caging.mission.supervisor.formation import Tick, cross_value, twisted
from hqp_caging.mission.supervisor.machine import Supervisor
from hqp_caging.mission.supervisor.phases import HANDLERS, PhaseHandler
from hqp_caging.mission.supervisor.setup import SupervisorSetup
from hqp_caging.mission.supervisor.state import SupervisorState

__all__ = [
    "HANDLERS",
    "Belief",
    "Phase",
    "PhaseHandler",
    "Plan",
    "Supervisor",
    "SupervisorSetup",
    "SupervisorState",
    "Tick",
    "VesselInfo",
    "cross_value",
    "twisted",
]
