"""Make a vehicle of either backend: :func:`connect` (opened, closed on exit) and
:func:`make_vehicle` (unopened).

::

    async with connect("udpin://127.0.0.1:14540", backend="mavsdk") as vehicle:
        await vehicle.wait_ready()

This module imports the backends, which import :mod:`mavlink_bridge.vehicle`; nothing
imports this one back.
"""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator
from typing import Unpack

from mavlink_bridge.mavsdk_backend import MavsdkVehicle
from mavlink_bridge.pymavlink_backend import PymavlinkVehicle
from mavlink_bridge.vehicle import Vehicle
from mavlink_bridge.vehicle_base import VehicleOptions

__all__ = ["BACKENDS", "connect", "make_vehicle"]

_CLASSES: dict[str, type[Vehicle]] = {"mavsdk": MavsdkVehicle, "pymavlink": PymavlinkVehicle}
BACKENDS = tuple(_CLASSES)
"""The backend names: ``("mavsdk", "pymavlink")``."""


def make_vehicle(
    url: str, *, backend: str = "pymavlink", **options: Unpack[VehicleOptions]
) -> Vehicle:
    """An unopened vehicle of ``backend`` (``await vehicle.open(timeout_s)`` it).

    Parameters
    ----------
    url : str
        Connection URL, either spelling (``udpin://127.0.0.1:14540``, ``tcp:127.0.0.1:5760``).
    backend : {"pymavlink", "mavsdk"}
    **options
        ``anchor``, ``tlog``, ``link_timeout_s``, ``telemetry_hz``: see
        :class:`~mavlink_bridge.vehicle_base.VehicleBase`.

    Raises
    ------
    ValueError
        Unknown backend or malformed URL.
    """
    cls = _CLASSES.get(backend)
    if cls is None:
        raise ValueError(f"backend {backend!r} is not one of {', '.join(BACKENDS)}")
    return cls(url, **options)


@contextlib.asynccontextmanager
async def connect(
    url: str,
    *,
    backend: str = "pymavlink",
    timeout_s: float = 10.0,
    **options: Unpack[VehicleOptions],
) -> AsyncIterator[Vehicle]:
    """Open a vehicle on ``url`` through ``backend``; closed on exit.

    Parameters
    ----------
    url, backend, **options
        As :func:`make_vehicle`.
    timeout_s : float
        For the autopilot's heartbeat.

    Raises
    ------
    ConnectionTimeout
        No autopilot heartbeat within ``timeout_s`` (with the port-layout hint).
    LinkOpenError
        The port cannot be opened.
    ValueError
        Unknown backend or malformed URL.
    """
    vehicle = make_vehicle(url, backend=backend, **options)
    await vehicle.open(timeout_s)
    try:
        yield vehicle
    finally:
        await vehicle.close()
