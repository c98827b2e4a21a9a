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

import ipaddress
import os
import socket
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav

__all__ = [
    "DIALECT",
    "Connection",
    "Message",
    "keep_on_loopback",
    "mav",
    "mavlink2_connection",
    "use_mavlink2",
]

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
    """``mavutil.mavlink_connection(device, **kwargs)`` speaking MAVLink 2, with a
    ``udpout`` to a loopback address kept on loopback (:func:`keep_on_loopback`).

    Returns pymavlink's ``mavfile`` (untyped: pymavlink ships no type information).
    """
    use_mavlink2()
    conn = mavutil.mavlink_connection(device, **kwargs)
    keep_on_loopback(conn)
    return conn


def keep_on_loopback(conn: Connection) -> None:
    """Bind a ``udpout`` socket that sends to a loopback address to loopback too.

    pymavlink leaves such a socket unbound, so the kernel binds it to every interface
    at its first send: a program on another machine could then send it packets (arm,
    fly). Bound to ``127.0.0.1``, it hears only this machine. Other connections are
    left as they are (a ``udpin`` or ``tcpin`` listens where its URL says).
    """
    port, dest = getattr(conn, "port", None), getattr(conn, "destination_addr", None)
    if getattr(conn, "udp_server", True) or dest is None or not isinstance(port, socket.socket):
        return
    host = str(dest[0])
    try:
        loopback = ipaddress.ip_address(host).is_loopback
    except ValueError:
        loopback = host == "localhost"
    if loopback and port.getsockname()[1] == 0:  # not bound yet
        port.bind(("127.0.0.1", 0))
