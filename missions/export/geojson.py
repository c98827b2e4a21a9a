"""The field, every UAV's paths and its photos as one GeoJSON FeatureCollection.

RFC 7946: WGS-84, positions ``[longitude, latitude]`` in degrees, rounded to 8
decimals (about a millimetre). Positions carry no third element: RFC 7946 would read
it as height above the ellipsoid, and the run's altitudes are above the field's ground
and mean sea level, so they go in the properties, in metres, with their datum in the
name. Each feature's ``kind`` tells what it is:

- ``field``: the field's square on the ground (a Polygon, counter-clockwise);
- ``flown``: a UAV's photo positions in step order (a LineString; the telemetry pose
  at arrival in flight, the lattice pose offline), with ``uav``, ``steps``,
  ``altitudes_m`` (above the field's ground) and ``alt_amsl_m``;
- ``planned``: the lattice poses the UAV was sent to, in the same order, with the
  same properties (the same line as ``flown`` for ``sim``);
- ``photo``: a Point per photo, with ``uav``, ``step``, ``altitude_m``,
  ``alt_amsl_m``, ``north_m``, ``east_m`` (field metres) and ``lattice`` (north
  index, east index, level).

A UAV with a single photo has no LineStrings (RFC 7946 wants two positions or more).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from autonomy.lattice import Pose
from missions import atomic
from missions.export.geodesy import GeoPoint, field_corners, to_geodetic
from missions.export.run import ExportRun, Photo

__all__ = ["paths_geojson", "write_geojson"]

_DECIMALS = 8


def _position(g: GeoPoint) -> list[float]:
    return [round(g.lon_deg, _DECIMALS), round(g.lat_deg, _DECIMALS)]


def _feature(geometry: dict[str, Any], properties: dict[str, Any]) -> dict[str, Any]:
    return {"type": "Feature", "geometry": geometry, "properties": properties}


def _field(run: ExportRun) -> dict[str, Any]:
    c = field_corners(run.anchor, run.size_m)
    ring = [_position(c[k]) for k in ("sw", "se", "ne", "nw", "sw")]
    props = {"kind": "field", "size_m": run.size_m, "cells": run.cells,
             "ground_alt_amsl_m": run.anchor.alt_amsl_m}  # fmt: skip
    return _feature({"type": "Polygon", "coordinates": [ring]}, props)


def _line(kind: str, uav: int, photos: Sequence[Photo], points: list[GeoPoint],
          altitudes_m: list[float]) -> dict[str, Any]:  # fmt: skip
    props = {
        "kind": kind,
        "uav": uav,
        "steps": [p.step for p in photos],
        "altitudes_m": altitudes_m,
        "alt_amsl_m": [g.alt_amsl_m for g in points],
    }
    return _feature({"type": "LineString", "coordinates": [_position(g) for g in points]}, props)


def _photo(p: Photo, g: GeoPoint) -> dict[str, Any]:
    props = {
        "kind": "photo",
        "uav": p.uav,
        "step": p.step,
        "altitude_m": p.altitude_m,
        "alt_amsl_m": g.alt_amsl_m,
        "north_m": p.north_m,
        "east_m": p.east_m,
        "lattice": [p.north_index, p.east_index, p.level],
    }
    return _feature({"type": "Point", "coordinates": _position(g)}, props)


def paths_geojson(run: ExportRun, photos: Sequence[Photo]) -> dict[str, Any]:
    """The FeatureCollection of the run: field, then per UAV its flown and planned
    lines, then every photo in step and UAV order."""
    a, lattice = run.anchor, run.config.lattice
    flown = {id(p): to_geodetic(a, p.north_m, p.east_m, p.altitude_m) for p in photos}
    features = [_field(run)]
    for uav in sorted({p.uav for p in photos}):
        mine = sorted((p for p in photos if p.uav == uav), key=lambda p: p.step)
        if len(mine) < 2:
            continue
        sent = [lattice.to_metres(Pose(p.north_index, p.east_index, p.level)) for p in mine]
        features.append(_line("flown", uav, mine, [flown[id(p)] for p in mine],
                              [p.altitude_m for p in mine]))  # fmt: skip
        features.append(_line("planned", uav, mine, [to_geodetic(a, *m) for m in sent],
                              [m[2] for m in sent]))  # fmt: skip
    features += [_photo(p, flown[id(p)]) for p in photos]
    return {"type": "FeatureCollection", "name": run.config.mission.name, "features": features}


def write_geojson(path: Path, run: ExportRun, photos: Sequence[Photo]) -> Path:
    """Write :func:`paths_geojson` to ``path`` (whole or not at all)."""
    text = json.dumps(paths_geojson(run, photos), allow_nan=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic.write_text(path, text + "\n")
    return path
