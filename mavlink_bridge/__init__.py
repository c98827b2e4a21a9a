"""Fly the planner's waypoints on a MAVLink vehicle (MAVSDK or pymavlink backends).

Empty for now: the vehicle interface arrives with the bridge issue. The package is
importable so that the layout of ARCHITECTURE.md holds from the first commit.
"""
