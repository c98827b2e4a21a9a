"""A bundled kinematic multicopter that speaks MAVLink like PX4 SITL (ARCHITECTURE.md).

``kinematics`` is the point-mass model (no MAVLink); ``vehicle`` wraps it in the
MAVLink 2 protocol over UDP with pymavlink (PX4 or ArduPilot flavour); ``missions`` is
the mission / geofence / rally transfer protocol.
"""
