"""The simulated world: terrain rasters, a virtual camera, the offline simulator.

May import :mod:`autonomy`; never :mod:`mavlink_bridge` or :mod:`missions`.
"""
