"""MAVLink 2 through pymavlink, chosen when a connection opens rather than at import.

pymavlink picks MAVLink 1 or 2 for its connections from the ``MAVLINK20`` environment
variable at the moment a dialect is set. :func:`mavlink2_connection` sets both right
before it opens a connection, so importing our modules changes nothing in the
process. Constants, encoders and parsers come straight from the MAVLink 2 dialect
module, :data:`mav`, which needs no environment at all.

Like :mod:`mavlink_bridge.modes`, this module imports nothing of the bridge, and the
stub vehicle uses it too.
"""

from __future__ import annotations

import os
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav

__all__ = ["DIALECT", "Connection", "Message", "mav", "mavlink2_connection", "use_mavlink2"]

DIALECT = "ardupilotmega"
Message = Any
"""A pymavlink message (pymavlink ships no type information)."""
Connection = Any
"""A pymavlink connection (``mavutil.mavfile``), untyped too."""


def use_mavlink2() -> None:
    """Make pymavlink's connections speak MAVLink 2 (needed for ``mission_type``)."""
    os.environ["MAVLINK20"] = "1"
    if mavutil.mavlink is not mav:
        mavutil.set_dialect(DIALECT)


def mavlink2_connection(device: str, **kwargs: Any) -> Connection:
    """``mavutil.mavlink_connection(device, **kwargs)`` speaking MAVLink 2.

    Returns pymavlink's ``mavfile`` (untyped: pymavlink ships no type information).
    """
    use_mavlink2()
    return mavutil.mavlink_connection(device, **kwargs)
