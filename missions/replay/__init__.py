"""``uavsense replay``: a flight log turned into the run folder of the mission it flew.

The decision loop is the one ``sim`` and ``fly`` run (:class:`autonomy.loop.Mission`);
a photo request is answered from the log: the virtual camera photographs the terrain
from the pose the log says the photo was taken at (``photos``), read from the log
(``scan``) of a ``fly`` run folder or of any ``.tlog``, ``.ulg`` or ``.bin`` (``run``).
``live`` re-publishes a log as a live MAVLink vehicle.
"""
