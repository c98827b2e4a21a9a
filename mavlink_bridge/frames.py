"""Field NED ↔ geodetic coordinates and MAVLink connection URLs.

The field frame is NED in metres from a geodetic anchor (the mission's SW-corner
origin, or the vehicle's home): ``(north_m, east_m, up_m)``, ``up_m`` above the
anchor's altitude; other altitudes say their datum (``alt_amsl_m``; ``alt_rel_m``,
above home). Conversions go through pymap3d (WGS-84), so they are right far from the
anchor too, not only on a 50 m field.

Connection URLs come in two spellings: pymavlink's ``udpin:HOST:PORT`` and MAVSDK's
``udpin://HOST:PORT``. :func:`parse_url` accepts both (and ``udpout``, ``udp``, ``tcp``,
``tcpin``, ``serial``) and gives each backend its own spelling back.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import pymap3d

__all__ = ["Anchor", "ConnectionUrl", "parse_url"]


@dataclass(frozen=True)
class Anchor:
    """The geodetic origin of a local NED frame.

    Parameters
    ----------
    lat_deg, lon_deg : float
    alt_amsl_m : float
        Altitude of the origin above mean sea level (WGS-84 ellipsoid height is used
        for both ends, so the difference is exact).
    """

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float

    def __post_init__(self) -> None:
        if not -90.0 <= self.lat_deg <= 90.0:
            raise ValueError(f"lat_deg must be in [-90, 90], got {self.lat_deg!r}")
        if not -180.0 <= self.lon_deg <= 180.0:
            raise ValueError(f"lon_deg must be in [-180, 180], got {self.lon_deg!r}")

    @classmethod
    def received(cls, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> Anchor | None:
        """The point a vehicle's message gives, or None if it names none (a latitude
        or longitude out of range, a value that is not finite): telemetry from a link
        is never trusted to be well formed."""
        values = (lat_deg, lon_deg, alt_amsl_m)
        if not all(math.isfinite(v) for v in values):
            return None
        if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
            return None
        return cls(*values)

    def to_geodetic(self, north_m: float, east_m: float, up_m: float) -> tuple[float, float, float]:
        """``(lat_deg, lon_deg, alt_amsl_m)`` of the point ``north_m``, ``east_m`` from the
        anchor and ``up_m`` above its altitude."""
        lat, lon, h = pymap3d.ned2geodetic(
            north_m, east_m, -up_m, self.lat_deg, self.lon_deg, self.alt_amsl_m
        )
        return float(lat), float(lon), float(h)

    def to_local(
        self, lat_deg: float, lon_deg: float, alt_amsl_m: float
    ) -> tuple[float, float, float]:
        """``(north_m, east_m, up_m)`` of a geodetic point: from the anchor, ``up_m`` above
        its altitude."""
        n, e, d = pymap3d.geodetic2ned(
            lat_deg, lon_deg, alt_amsl_m, self.lat_deg, self.lon_deg, self.alt_amsl_m
        )
        return float(n), float(e), float(-d)


_SCHEMES = ("udpin", "udpout", "udp", "tcp", "tcpin", "serial")
_PAT = re.compile(r"^(?P<scheme>[a-z]+):(?://)?(?P<rest>.+)$")


@dataclass(frozen=True)
class ConnectionUrl:
    """A parsed connection endpoint.

    Attributes
    ----------
    scheme : str
        ``udpin`` (listen), ``udpout`` (send to), ``tcp`` (connect), ``tcpin`` (listen),
        ``serial``. MAVSDK's ``udp://`` means listen and becomes ``udpin``.
    host : str
        Host for network schemes; the device path for ``serial``.
    port : int
        Port, or the baud rate for ``serial``.
    """

    scheme: str
    host: str
    port: int

    @property
    def pymavlink(self) -> str:
        """The spelling ``mavutil.mavlink_connection`` takes."""
        if self.scheme == "serial":
            return self.host  # with baud=self.port
        return f"{self.scheme}:{self.host}:{self.port}"

    def pymavlink_kwargs(self) -> dict[str, int]:
        """Extra arguments of ``mavutil.mavlink_connection`` (the baud rate of a serial
        port)."""
        return {"baud": self.port} if self.scheme == "serial" else {}

    @property
    def mavsdk(self) -> str:
        """The spelling MAVSDK 4.x ``add_any_connection`` takes."""
        if self.scheme == "serial":
            return f"serial://{self.host}:{self.port}"
        return f"{self.scheme}://{self.host}:{self.port}"


def parse_url(url: str) -> ConnectionUrl:
    """Parse ``udpin:127.0.0.1:14540``, ``udpin://127.0.0.1:14540``, ``tcp:127.0.0.1:5760``,
    ``serial:///dev/ttyUSB0:57600`` and the like. A listening URL without a host
    (``udpin://:14540``) listens on loopback.

    Raises
    ------
    ValueError
        Naming the URL and the accepted forms.
    """
    hint = (
        f"connection URL {url!r}: expected SCHEME:HOST:PORT or SCHEME://HOST:PORT with "
        f"SCHEME one of {', '.join(_SCHEMES)} (e.g. udpin://127.0.0.1:14540, "
        "tcp:127.0.0.1:5760, serial:///dev/ttyUSB0:57600)"
    )
    m = _PAT.match(url.strip())
    if not m or m["scheme"] not in _SCHEMES:
        raise ValueError(hint)
    scheme, rest = m["scheme"], m["rest"]
    host, sep, port = rest.rpartition(":")
    if not sep or not port.isdigit():
        raise ValueError(hint)
    if scheme == "udp":
        scheme = "udpin"  # MAVSDK's bare udp:// listens
    if not host and scheme in ("udpin", "tcpin"):
        # Loopback unless asked: every interface (0.0.0.0) lets any machine on the
        # network command the vehicle; a remote link names its address or 0.0.0.0.
        host = "127.0.0.1"
    port_n = int(port)
    if scheme != "serial" and not 0 < port_n < 65536:
        raise ValueError(f"connection URL {url!r}: port {port_n} is not in 1..65535")
    if scheme == "serial" and not host:
        raise ValueError(hint)
    return ConnectionUrl(scheme, host, port_n)
