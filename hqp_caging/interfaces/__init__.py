"""What the layers exchange: no dependencies beyond numpy and the exception root.

=====================  =========================================================
``estimate``           :class:`StateEstimate`: one vessel's estimated state
``actuation``          :class:`ActuatorCommand`: thrusters and rudder of one hull
``loop``               :class:`VelocityLoop`: the low-level loop the plant runs
``peer``               :class:`PeerMessage`: what a vessel tells its peer
``phase``              :class:`Phase` and the mission order
``geometry``           stacked positions, angles, frames
``geodesy``            latitude/longitude <-> local east/north metres
``hull``               :class:`VesselParams`: the hull's model coefficients
=====================  =========================================================

Frames: local x east / y north [m]; yaw counter-clockwise from east [rad]
(ENU); compass headings clockwise from north [deg] only at the edges
(scenario files, sensors, MAVLink).
"""

from hqp_caging.interfaces.actuation import STOP, ActuatorCommand
from hqp_caging.interfaces.estimate import ESTIMATE_COLUMNS, StateEstimate
from hqp_caging.interfaces.loop import LoopFactory, VelocityLoop
from hqp_caging.interfaces.peer import PeerMessage
from hqp_caging.interfaces.phase import MISSION_ORDER, MOVING_PHASES, Phase, peer_is_ahead

__all__ = [
    "ESTIMATE_COLUMNS",
    "MISSION_ORDER",
    "MOVING_PHASES",
    "STOP",
    "ActuatorCommand",
    "LoopFactory",
    "PeerMessage",
    "Phase",
    "StateEstimate",
    "VelocityLoop",
    "peer_is_ahead",
]
