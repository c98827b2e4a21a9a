"""Watching a mission: the web view of ``uavsense view`` and ``--view``, and animations.

:mod:`missions.view.server` serves a run folder's page (live while the run writes it);
:mod:`missions.view.animate` turns a run folder into a GIF or MP4; both draw the maps
with :mod:`missions.view.palette`.
"""
