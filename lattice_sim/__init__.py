"""The simulated world: terrain rasters, a virtual camera, the offline simulator.

May import :mod:`autonomy`; never :mod:`missions`, and of :mod:`mavlink_bridge` only
the MAVLink vocabulary both ends of a link share (``mavlink_bridge.modes``,
``mavlink_bridge.dialect``; see docs/architecture.md §1).
"""
