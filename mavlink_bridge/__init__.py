"""Fly the planner's waypoints on a MAVLink vehicle (MAVSDK or pymavlink backends).

Start at :mod:`mavlink_bridge.connect` (``connect``, ``make_vehicle``), which gives a
:class:`mavlink_bridge.vehicle.Vehicle`. This package never imports :mod:`autonomy`,
:mod:`lattice_sim` or :mod:`missions`: it speaks poses in metres and degrees. Importing
it (or any module of it) changes nothing in the process: MAVLink 2 is chosen when a
connection opens (:mod:`mavlink_bridge.dialect`), MAVSDK's log is taken over when a
MAVSDK vehicle first opens.
"""
