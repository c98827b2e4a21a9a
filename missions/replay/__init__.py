"""``uavsense replay``: a flight log turned into the run folder of the mission it flew.

The decision loop is the one ``sim`` and ``fly`` run (:class:`autonomy.loop.Mission`);
a photo request is answered from the log: the virtual camera photographs the terrain
from the pose the log says the photo was taken at. ``photos`` finds a log's photos by
a rule, ``scan`` reads a log once, ``plan`` makes the mission and every photo's pose
(of a ``fly`` run folder or of any ``.tlog``, ``.ulg`` or ``.bin``), ``run`` replays it,
``command`` is what the command line prints. Re-publishing a log as a live vehicle is
:mod:`mavlink_bridge.playback`.
"""
