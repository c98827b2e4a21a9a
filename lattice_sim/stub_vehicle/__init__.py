"""A bundled kinematic multicopter that speaks MAVLink 2 like PX4 or ArduCopter SITL.

``vehicle`` is the I/O loop (:class:`~.vehicle.StubVehicle`, configured by
:class:`~.config.StubConfig`) around ``autopilot``, the socket-free state machine
(modes, arming, take-off, landing, return, failsafes, missions) written in a
flavour-neutral vocabulary that ``flavours`` maps to PX4 and ArduCopter.
``kinematics`` is the point-mass model; ``commands`` (by MAV_CMD id), ``telemetry`` (by
message id), ``dispatch``, ``setpoints``, ``params`` and ``missions`` (the mission,
geofence and rally transfer protocol) speak MAVLink; ``link`` injects faults.
``docs/mavlink.md`` describes the protocol side.

Importing the package imports neither pymavlink nor the vehicle: only the home of PX4
SITL, which mission configurations share with the stub.
"""

from lattice_sim.stub_vehicle.frames import PX4_SITL_HOME, GeoPoint

__all__ = ["PX4_SITL_HOME", "GeoPoint"]
