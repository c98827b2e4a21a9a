"""GeoTIFFs read back with rasterio: CRS, geotransform, shape, band names and values."""

import math

import numpy as np
import pytest

from missions.export.geodesy import field_corners
from missions.export.run import load_run
from missions.export.writer import export_run

rasterio = pytest.importorskip("rasterio")

# (overrides, EPSG, UTM zone): the default anchor; the southern hemisphere; Norway,
# 2.9° from its zone's central meridian, where grid north is 2.5° off true north.
ANCHORS = [
    ((), 32632, 32),
    (("field.origin_lat_deg=-33.9", "field.origin_lon_deg=18.4", "field.origin_alt_amsl_m=12.0"),
     32734, 34),
    (("field.origin_lat_deg=60.0", "field.origin_lon_deg=11.9"), 32632, 32),
]  # fmt: skip


def _at(t, col, row):
    """Easting and northing of pixel position ``(col, row)`` (the affine written out:
    affine's own ``*`` is deprecated and its ``@`` is recent)."""
    return (t.a * col + t.b * row + t.c, t.d * col + t.e * row + t.f)


def _read(path):
    with rasterio.open(path) as ds:
        return ds.crs.to_epsg(), ds.transform, ds.read(), ds.descriptions, ds.nodata, ds.tags()


@pytest.mark.parametrize(("overrides", "epsg", "zone"), ANCHORS)
def test_rasters_sit_on_the_field_in_its_utm_zone(sim_run, tmp_path, utm, overrides, epsg, zone):
    folder = sim_run("field.cells=80", *overrides)
    export_run(folder, tmp_path, ["geotiff"])
    run = load_run(folder)
    crs, t, bands, _, nodata, tags = _read(tmp_path / "belief.tif")
    assert crs == epsg and nodata is None and bands.shape == (1, 80, 80)
    corners = field_corners(run.anchor, 50.0)
    ref = {k: np.array(utm(g.lat_deg, g.lon_deg, zone)) for k, g in corners.items()}
    # Pixel corners land on the field's corners (to a millimetre), whatever the
    # convergence: the origin is the north-west corner, 50 m north of the anchor.
    for (col, row), name in {(0, 0): "nw", (80, 0): "ne", (80, 80): "se", (0, 80): "sw"}.items():
        assert math.dist(_at(t, col, row), ref[name]) < 1e-3, name
    # A cell's centre is where docs/run-folder.md §6 puts it: north L - (r + 1/2) c, east
    # (q + 1/2) c.
    c = 50.0 / 80
    for r, q in ((0, 0), (79, 79), (13, 61)):
        g = run.anchor.to_geodetic(50.0 - (r + 0.5) * c, (q + 0.5) * c, 0.0)
        assert math.dist(_at(t, q + 0.5, r + 0.5), utm(g[0], g[1], zone)) < 1e-3
    # Cells are 0.625 m on the field's ground; on the grid, times UTM's scale factor
    # there and the elevation factor (the grid is on the ellipsoid, the field at h).
    col_m, row_m = math.hypot(t.a, t.d), math.hypot(t.b, t.e)
    assert col_m == pytest.approx(row_m, rel=1e-6)
    radius_m, h = 6_371_000.0, run.anchor.alt_amsl_m
    x_m = (ref["sw"][0] - 500_000.0) / (0.9996 * radius_m)
    scale = 0.9996 * (1 + x_m**2 / 2) * radius_m / (radius_m + h)
    assert col_m == pytest.approx(c * scale, rel=3e-6)
    assert tags["GRID"].startswith("field frame")


def test_north_up_rasters_start_at_the_anchor(sim_run, tmp_path, utm):
    folder = sim_run("field.cells=80", *ANCHORS[2][0])
    export_run(folder, tmp_path, ["geotiff"], north_up=True)
    _, t, *_ = _read(tmp_path / "truth.tif")
    e_sw, n_sw = utm(60.0, 11.9, 32)
    assert (t.b, t.d) == (0.0, 0.0) and (t.a, t.e) == (0.625, -0.625)
    assert t.c == pytest.approx(e_sw, abs=1e-3) and t.f == pytest.approx(n_sw + 50.0, abs=1e-3)
    # What north-up costs here: the true north-west corner is metres off the raster's.
    nw = load_run(folder).anchor.to_geodetic(50.0, 0.0, 0.0)
    assert math.dist((t.c, t.f), utm(nw[0], nw[1], 32)) > 2.0


def test_values_and_band_names_are_the_archives(sim_run, tmp_path):
    folder = sim_run("team.uavs=3", "field.cells=80")
    export_run(folder, tmp_path, ["geotiff"])
    with np.load(folder / "belief_final.npz") as d:
        belief, truth = d["belief"], d["truth"]
    _, _, bands, names, nodata, tags = _read(tmp_path / "belief.tif")
    assert bands.dtype == np.float32 and bands.shape == (3, 80, 80) and nodata is None
    assert np.array_equal(bands, belief.astype(np.float32))
    assert not np.array_equal(bands[0], bands[1])  # one band per UAV, in UAV order
    assert names == ("P(m=1) UAV 0", "P(m=1) UAV 1", "P(m=1) UAV 2")
    assert tags["MISSION"] == "quickstart" and "belief_final.npz" in tags["CONTENT"]
    _, _, grid, names, nodata, tags = _read(tmp_path / "truth.tif")
    assert grid.dtype == np.uint8 and grid.shape == (1, 80, 80) and nodata is None
    assert np.array_equal(grid[0], truth) and 0 < grid.mean() < 1
    assert names == ("ground truth (1 = vegetation)",)


def test_row_zero_is_the_north_edge(sim_run, tmp_path):
    # The sweep photographs from above the SW corner, then heads east along the south
    # edge: only the bottom rows (south) and left columns (west) were observed.
    folder = sim_run("field.cells=80")
    export_run(folder, tmp_path, ["geotiff"])
    with rasterio.open(tmp_path / "belief.tif") as ds:
        belief = ds.read(1)
        sw_corner = ds.index(*_at(ds.transform, 0.5, 79.5))
    changed = np.abs(belief - 0.5) > 1e-6
    rows, cols = np.nonzero(changed)
    assert rows.min() > 40 and cols.min() == 0 and rows.max() == 79
    assert changed[sw_corner]


def test_gdal_warps_the_rotated_raster_as_qgis_does(sim_run, tmp_path):
    # QGIS shows a raster with rotation terms through GDALAutoCreateWarpedVRT (nearest
    # neighbour), which is rasterio's WarpedVRT: every north-up pixel whose centre lies
    # well inside one of our cells must show that cell.
    from rasterio.vrt import WarpedVRT

    folder = sim_run("field.cells=80", *ANCHORS[2][0])  # 2.5° of rotation
    export_run(folder, tmp_path, ["geotiff"])
    with np.load(folder / "belief_final.npz") as d:
        truth = d["truth"]
    with rasterio.open(tmp_path / "truth.tif") as ds, WarpedVRT(ds) as vrt:
        src, t = ds.transform, vrt.transform
        assert vrt.crs == ds.crs and (t.b, t.d) == (0.0, 0.0)
        warped = vrt.read(1)
    i, j = np.mgrid[0 : warped.shape[0], 0 : warped.shape[1]]
    x, y = t.c + (j + 0.5) * t.a, t.f + (i + 0.5) * t.e
    inverse = np.linalg.inv([[src.a, src.b], [src.d, src.e]])
    col, row = inverse @ np.stack([(x - src.c).ravel(), (y - src.f).ravel()])
    col, row = col.reshape(x.shape), row.reshape(x.shape)
    inside = (col >= 0) & (col < 80) & (row >= 0) & (row < 80)
    central = inside & (np.abs(col % 1 - 0.5) < 0.25) & (np.abs(row % 1 - 0.5) < 0.25)
    assert central.sum() > 1000
    want = truth[row[central].astype(int), col[central].astype(int)]
    assert np.array_equal(warped[central], want)
