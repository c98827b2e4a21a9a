"""What a flight needs of the mission before anything is written: one valid URL per
UAV, a lattice below the altitude limit, a readable signing key (``sim`` needs none of
it).
"""

from __future__ import annotations

from mavlink_bridge import signing
from mavlink_bridge.frames import parse_url
from missions.config import MissionConfig, MissionError

__all__ = ["check_flight", "signing_key"]


def signing_key(cfg: MissionConfig) -> bytes | None:
    """The MAVLink 2 signing key of ``vehicle.signing_key_file`` (None: unsigned).

    Raises
    ------
    MissionError
        The file cannot be read or is empty (the message names the file, never a key).
    """
    path = cfg.vehicle.signing_key_file
    if not path:
        return None
    try:
        return signing.load_key(path)
    except signing.SigningError as exc:
        raise MissionError(f"vehicle.signing_key_file: {exc}") from None


def check_flight(cfg: MissionConfig) -> None:
    """What only a flight needs of the mission: one valid URL per UAV, a lattice below
    ``vehicle.max_altitude_m`` (``sim`` may explore any lattice), a readable signing
    key file if one is named."""
    signing_key(cfg)
    v = cfg.vehicle
    urls = v.urls()
    if urls is not None:
        if len(urls) != cfg.team.uavs:
            raise MissionError(
                f"vehicle.connect = {v.connect!r}: needs one URL per UAV ({cfg.team.uavs}, "
                "team.uavs), separated by commas (or --vehicle once per UAV), or 'stub'"
            )
        for url in urls:
            try:
                parse_url(url)
            except ValueError as exc:
                raise MissionError(f"vehicle.connect: {exc}") from None
        if len(set(urls)) != len(urls):
            raise MissionError(f"vehicle.connect = {v.connect!r}: lists one URL twice")
    top_m = cfg.lattice.altitude_m(cfg.lattice.levels - 1)
    if top_m > v.max_altitude_m:
        raise MissionError(
            f"vehicle.max_altitude_m = {v.max_altitude_m}: the lattice's top level is "
            f"{top_m:.1f} m; lower lattice.levels or field.size_m, or raise the limit if the "
            "airspace allows"
        )
