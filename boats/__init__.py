"""Boat-side code: drivers, the boat-to-boat link, the on-board node, software in the loop.

* :mod:`boats.driver`: the driver interface (:class:`Driver`, :class:`VehicleState`,
  :class:`Health`, :class:`CommandMode`) and the telemetry -> estimate conversion;
* :mod:`boats.sim_driver`: :class:`SimDriver`, a simulated vehicle in-process;
* :mod:`boats.mavlink_driver`: :class:`MavlinkDriver`, ArduPilot Rover over MAVLink 2;
* :mod:`boats.vehicle`: the Rover autopilot model on the project's simulated hulls;
* :mod:`boats.vehicle_sim`: :class:`VehicleSimulator`, both boats as MAVLink vehicles on UDP;
* :mod:`boats.link`: the authenticated UDP boat-to-boat message (:class:`PeerLink`);
* :mod:`boats.safety`: :class:`SafetyMonitor` (autopilot link, GPS fix, geofence);
* :mod:`boats.node`: :class:`Node`, one boat's supervisor + merger + low level on the vehicle clock;
* :mod:`boats.rehearse`: :func:`rehearse`, simulator + two nodes as three processes;
* :mod:`boats.config`, :mod:`boats.keys`, :mod:`boats.frames`, :mod:`boats.errors`.

Submodules that need pymavlink (``mavlink_driver``, ``vehicle_sim``) import it
lazily; install it with the ``mavlink`` extra. The names below load their
module on first use, so ``import boats.node`` on a boat loads neither the
vehicle simulator nor the simulator it runs on.
"""

from __future__ import annotations

from hqp_caging._lazy import lazy_getattr

_LAZY = {
    "CommandEvent": "boats.driver",
    "CommandGate": "boats.safety",
    "RejectLog": "boats.rejects",
    "PeerLimits": "boats.link",
    "BoatConfig": "boats.config",
    "DriverConfig": "boats.config",
    "LinkCheckConfig": "boats.config",
    "load_boat_config": "boats.config",
    "CommandMode": "boats.driver",
    "Driver": "boats.driver",
    "Health": "boats.driver",
    "VehicleState": "boats.driver",
    "estimate_from_state": "boats.driver",
    "BoatError": "boats.errors",
    "DriverError": "boats.errors",
    "PacketError": "boats.errors",
    "generate_key": "boats.keys",
    "link_key": "boats.keys",
    "load_key": "boats.keys",
    "LinkReceiver": "boats.link",
    "LinkStats": "boats.link",
    "PeerLink": "boats.link",
    "WireState": "boats.link",
    "decode": "boats.link",
    "encode": "boats.link",
    "MavlinkDriver": "boats.mavlink_driver",
    "Node": "boats.node",
    "NodeResult": "boats.node",
    "write_node_outputs": "boats.node",
    "RehearsalResult": "boats.rehearse",
    "rehearse": "boats.rehearse",
    "SafetyConfig": "boats.safety",
    "SafetyEvent": "boats.safety",
    "SafetyMonitor": "boats.safety",
    "SimDriver": "boats.sim_driver",
    "Autopilot": "boats.vehicle",
    "AutopilotConfig": "boats.vehicle",
    "VehicleFleet": "boats.vehicle",
    "VehicleSimulator": "boats.vehicle_sim",
}

__all__ = sorted(_LAZY)


__getattr__ = lazy_getattr(__name__, _LAZY)
