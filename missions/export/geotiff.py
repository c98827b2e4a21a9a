"""The final beliefs and the ground truth as GeoTIFFs in the field's UTM zone.

The rasters keep the run's cells exactly (no resampling): row 0 is the field's north
edge, column 0 its west edge (docs/run-folder.md §1.3). The field frame is north and
east at the anchor, which UTM's grid is not: grid north turns from true north by the
meridian convergence (0.33° at PX4 SITL's home, up to ~3° at a zone's edge), and grid
metres are ground metres times the scale factor (0.9996 … 1.001) and the elevation
factor R / (R + h). So by default the geotransform is the affine map that puts the
field's corners where they are on the grid (small rotation terms, which GDAL applies
and QGIS shows through GDAL's warped VRT); ``north_up=True`` writes the
plain north-up transform instead (the anchor's UTM plus ``field.size_m`` north as
origin, square cells of ``field.size_m / field.cells``), for tools that refuse rotated
rasters, at the cost of misplacing the far corners by up to the field's diagonal ×
convergence (0.41 m on a 50 m field in Zurich, 3.1 m at 60° N, 11.9° E).

rasterio is optional (``pip install 'uavsense[geo]'``); it brings GDAL and PROJ, which
also convert the corners to UTM.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from missions import atomic
from missions.config import MissionError
from missions.export.geodesy import GeoPoint, UtmZone, field_corners, utm_zone
from missions.export.run import Beliefs, ExportRun

__all__ = ["field_transform", "require_rasterio", "to_utm", "write_belief", "write_truth"]

_INSTALL = "pip install 'uavsense[geo]'"


def require_rasterio() -> ModuleType:
    """The rasterio module, or a MissionError that says how to install it."""
    try:
        import rasterio
        import rasterio.warp
    except ImportError as exc:
        raise MissionError(
            f"GeoTIFF export needs rasterio, which is not installed ({exc}): {_INSTALL} "
            "(or leave out --geotiff)"
        ) from None
    return rasterio


def to_utm(points: list[GeoPoint], zone: UtmZone) -> list[tuple[float, float]]:
    """``(easting_m, northing_m)`` of each point in ``zone`` (PROJ, through rasterio)."""
    rasterio = require_rasterio()
    crs = rasterio.crs.CRS
    # rasterio's EPSG:4326 takes (longitude, latitude), the GIS order.
    xs, ys = rasterio.warp.transform(
        crs.from_epsg(4326),
        crs.from_epsg(zone.epsg),
        [p.lon_deg for p in points],
        [p.lat_deg for p in points],
    )
    return [(float(x), float(y)) for x, y in zip(xs, ys, strict=True)]


def field_transform(run: ExportRun, *, north_up: bool = False) -> tuple[Any, UtmZone]:
    """The geotransform (an ``affine.Affine``: pixel column, row → easting, northing)
    of the run's rasters, and the UTM zone of the field's anchor."""
    rasterio = require_rasterio()
    a = run.anchor
    zone = utm_zone(a.lat_deg, a.lon_deg)
    corners = field_corners(a, run.size_m)
    (e_nw, n_nw), (e_ne, n_ne), (e_sw, n_sw) = to_utm(
        [corners["nw"], corners["ne"], corners["sw"]], zone
    )
    n = run.cells
    if north_up:
        # The anchor (south-west corner) exact; the others off by the convergence.
        c = run.size_m / n
        return rasterio.Affine(c, 0.0, e_sw, 0.0, -c, n_sw + run.size_m), zone
    # Column steps run west → east along the north edge, row steps north → south
    # along the west edge: the exact images of the cells' sides on the grid.
    col = ((e_ne - e_nw) / n, (n_ne - n_nw) / n)
    row = ((e_sw - e_nw) / n, (n_sw - n_nw) / n)
    return rasterio.Affine(col[0], row[0], e_nw, col[1], row[1], n_nw), zone


def _write(
    run: ExportRun,
    path: Path,
    bands: np.ndarray,
    descriptions: list[str],
    tags: dict[str, str],
    north_up: bool,
) -> Path:
    rasterio = require_rasterio()
    transform, zone = field_transform(run, north_up=north_up)
    count, height, width = bands.shape
    profile = {
        "driver": "GTiff",
        "width": width,
        "height": height,
        "count": count,
        "dtype": bands.dtype.name,
        "crs": rasterio.crs.CRS.from_epsg(zone.epsg),
        "transform": transform,
        "nodata": None,  # every cell is a value: a belief, or 0/1 truth
        "compress": "deflate",
        "predictor": 3 if bands.dtype.kind == "f" else 2,
    }
    cfg = run.config
    common = {
        "MISSION": cfg.mission.name,
        "SEED": str(cfg.mission.seed),
        "RUN_FOLDER": str(run.folder.resolve()),
        "FIELD_ANCHOR": f"{run.anchor.lat_deg!r}, {run.anchor.lon_deg!r}, "
        f"{run.anchor.alt_amsl_m!r} m AMSL (south-west corner, on the ground)",
        "FIELD_SIZE_M": repr(run.size_m),
        "GRID": "north-up" if north_up else "field frame (true north at the anchor)",
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic.replacing(path) as tmp, rasterio.open(tmp, "w", **profile) as ds:
        ds.write(bands)
        ds.update_tags(**common, **tags)
        for i, text in enumerate(descriptions, start=1):
            ds.set_band_description(i, text)
    return path


def write_belief(run: ExportRun, beliefs: Beliefs, path: Path, *, north_up: bool = False) -> Path:
    """The final P(m = 1) as float32, one band per UAV (band k + 1 is UAV k)."""
    bands = beliefs.belief.astype(np.float32)
    names = [f"P(m=1) UAV {k}" for k in range(bands.shape[0])]
    tags = {"CONTENT": "final belief P(m=1) per UAV, from belief_final.npz"}
    return _write(run, path, bands, names, tags, north_up)


def write_truth(run: ExportRun, beliefs: Beliefs, path: Path, *, north_up: bool = False) -> Path:
    """The ground truth as uint8 (1 = vegetation), one band."""
    bands = beliefs.truth.astype(np.uint8)[np.newaxis]
    tags = {"CONTENT": f"ground truth, 1 = vegetation, from {beliefs.truth_from}"}
    return _write(run, path, bands, ["ground truth (1 = vegetation)"], tags, north_up)
