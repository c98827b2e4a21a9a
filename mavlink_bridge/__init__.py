"""Fly the planner's waypoints on a MAVLink vehicle (MAVSDK or pymavlink backends).

So far: ``frames`` (field NED ↔ geodetic through pymap3d, connection URLs in both
spellings). The ``Vehicle`` interface and its backends arrive with the bridge issue.
This package never imports :mod:`autonomy` or :mod:`lattice_sim`: it speaks poses in
metres and degrees.
"""
