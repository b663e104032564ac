"""Boat-side code: drivers, the boat-to-boat link, the on-board node, software in the loop.

* :mod:`boats.driver`: the driver interface (:class:`Driver`, :class:`VehicleState`,
  :class:`Health`, :class:`CommandMode`) and the telemetry -> estimate conversion;
* :mod:`boats.sim_driver`: :class:`SimDriver`, a simulated vehicle in-process;
* :mod:`boats.mavlink_driver`: :class:`MavlinkDriver`, ArduPilot Rover over MAVLink 2;
* :mod:`boats.vehicle`: the Rover autopilot model on the project's simulated hulls;
* :mod:`boats.vehicle_sim`: :class:`VehicleSimulator`, both boats as MAVLink vehicles on UDP;
* :mod:`boats.link`: the authenticated UDP boat-to-boat message (:class:`PeerLink`);
* :mod:`boats.safety`: :class:`SafetyMonitor` (autopilot link, GPS fix, geofence, faults)
  and :class:`CommandGate` (every velocity command, between merger and driver);
* :mod:`boats.signing`: MAVLink 2 signing, signature checked before the timestamp;
* :mod:`boats.rejects`: :class:`RejectLog`, rejections by reason, rate-limited warnings;
* :mod:`boats.node`: :class:`Node`, one boat's supervisor + merger + low level on the vehicle clock;
* :mod:`boats.rehearse`: :func:`rehearse`, simulator + two nodes as three processes;
* :mod:`boats.config`, :mod:`boats.keys`, :mod:`boats.frames`, :mod:`boats.errors`.

Submodules that need pymavlink (``mavlink_driver``, ``vehicle_sim``) import it
lazily; install it with the ``mavlink`` extra.
"""

from boats.config import BoatConfig, DriverConfig, LinkCheckConfig, load_boat_config
from boats.driver import (
    CommandEvent,
    CommandMode,
    Driver,
    Health,
    VehicleState,
    estimate_from_state,
)
from boats.errors import BoatError, DriverError, PacketError
from boats.keys import generate_key, link_key, load_key
from boats.link import LinkReceiver, LinkStats, PeerLimits, PeerLink, WireState, decode, encode
from boats.mavlink_driver import MavlinkDriver
from boats.node import Node, NodeResult, write_node_outputs
from boats.rehearse import RehearsalResult, rehearse
from boats.rejects import RejectLog
from boats.safety import CommandGate, SafetyConfig, SafetyEvent, SafetyMonitor
from boats.sim_driver import SimDriver
from boats.vehicle import Autopilot, AutopilotConfig, VehicleFleet
from boats.vehicle_sim import VehicleSimulator

__all__ = [
    "Autopilot",
    "AutopilotConfig",
    "BoatConfig",
    "BoatError",
    "CommandEvent",
    "CommandGate",
    "CommandMode",
    "Driver",
    "DriverConfig",
    "DriverError",
    "Health",
    "LinkCheckConfig",
    "LinkReceiver",
    "LinkStats",
    "MavlinkDriver",
    "Node",
    "NodeResult",
    "PacketError",
    "PeerLimits",
    "PeerLink",
    "RehearsalResult",
    "RejectLog",
    "SafetyConfig",
    "SafetyEvent",
    "SafetyMonitor",
    "SimDriver",
    "VehicleFleet",
    "VehicleSimulator",
    "VehicleState",
    "WireState",
    "decode",
    "encode",
    "estimate_from_state",
    "generate_key",
    "link_key",
    "load_boat_config",
    "load_key",
    "rehearse",
    "write_node_outputs",
]
