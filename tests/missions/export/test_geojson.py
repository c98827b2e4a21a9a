"""The GeoJSON: RFC 7946 structure, [lon, lat] order, and everything where it belongs."""

import csv
import itertools
import json
import math

import pymap3d
import pytest

from missions.export.writer import export_run

ANCHOR = (47.397742, 8.545594, 488.0)


def _strict(path):
    def refuse(name):
        raise ValueError(f"{name} is not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


def _ned(lon, lat, anchor=ANCHOR):
    """Field metres (north, east) of a GeoJSON position, through pymap3d directly."""
    n, e, _ = pymap3d.geodetic2ned(lat, lon, anchor[2], *anchor)
    return n, e


@pytest.fixture(scope="module")
def sweep(sim_run, tmp_path_factory):
    folder = sim_run()
    out = tmp_path_factory.mktemp("geojson")
    export_run(folder, out, ["geojson"])
    return folder, _strict(out / "paths.geojson")


def test_a_feature_collection_of_the_field_paths_and_photos(sweep):
    _, data = sweep
    assert data["type"] == "FeatureCollection" and "crs" not in data  # RFC 7946: WGS-84
    kinds = [f["properties"]["kind"] for f in data["features"]]
    assert kinds == ["field", "flown", "planned"] + ["photo"] * 9
    for f in data["features"]:
        assert f["type"] == "Feature" and set(f) == {"type", "geometry", "properties"}


def test_positions_are_lon_lat_on_the_anchor(sweep):
    _, data = sweep
    field = data["features"][0]["geometry"]
    assert field["type"] == "Polygon"
    ring = field["coordinates"][0]
    assert ring[0] == ring[-1] and len(ring) == 5
    # [longitude, latitude]: the anchor is at 8.5° E, 47.4° N.
    assert ring[0] == [pytest.approx(ANCHOR[1], abs=1e-8), pytest.approx(ANCHOR[0], abs=1e-8)]
    corners = [_ned(*p) for p in ring[:4]]
    for got, want in zip(corners, [(0, 0), (0, 50), (50, 50), (50, 0)], strict=True):
        assert math.dist(got, want) < 2e-3  # 8 decimals: about a millimetre
    # The exterior ring is counter-clockwise (RFC 7946 §3.1.6): positive shoelace area.
    area = sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in itertools.pairwise(ring))
    assert area > 0


def test_the_flown_line_and_the_photos_follow_the_trajectory(sweep):
    folder, data = sweep
    summary = json.loads((folder / "summary.json").read_text())
    with (folder / "trajectory.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    flown = data["features"][1]
    line = flown["geometry"]["coordinates"]
    assert flown["geometry"]["type"] == "LineString" and len(line) == len(rows) == 9
    start = summary["start"][0]
    assert math.dist(_ned(*line[0]), (start["north_m"], start["east_m"])) < 2e-3
    for pos, row in zip(line, rows, strict=True):
        assert len(pos) == 2  # no third element: altitudes are not ellipsoidal heights
        assert math.dist(_ned(*pos), (float(row["north_m"]), float(row["east_m"]))) < 2e-3
    assert line[-1][0] > line[0][0] and line[-1][1] == pytest.approx(line[0][1], abs=1e-8)
    props = flown["properties"]
    assert props["uav"] == 0 and props["steps"] == list(range(9))
    assert props["altitudes_m"] == [float(r["altitude_m"]) for r in rows]
    assert props["alt_amsl_m"][0] == pytest.approx(488.0 + float(rows[0]["altitude_m"]), abs=1e-3)
    photos = data["features"][3:]
    for photo, row in zip(photos, rows, strict=True):
        p = photo["properties"]
        assert photo["geometry"]["type"] == "Point"
        assert (p["step"], p["uav"], p["altitude_m"]) == (
            int(row["step"]), int(row["uav"]), float(row["altitude_m"]))  # fmt: skip
        assert p["lattice"] == [int(row[k]) for k in ("north_index", "east_index", "level")]
        where = _ned(*photo["geometry"]["coordinates"])
        assert math.dist(where, (p["north_m"], p["east_m"])) < 2e-3


def test_a_team_has_a_line_per_uav(sim_run, tmp_path):
    export_run(sim_run("team.uavs=3", "field.cells=80"), tmp_path, ["geojson"])
    data = _strict(tmp_path / "paths.geojson")
    lines = [f["properties"] for f in data["features"] if f["geometry"]["type"] == "LineString"]
    assert [(p["kind"], p["uav"]) for p in lines] == [
        (k, u) for u in range(3) for k in ("flown", "planned")]  # fmt: skip
    photos = [f["properties"] for f in data["features"] if f["properties"]["kind"] == "photo"]
    assert [(p["step"], p["uav"]) for p in photos] == [(s, u) for s in range(9) for u in range(3)]


def test_the_planned_line_is_the_lattice_the_flight_was_sent_to(fly_run, tmp_path):
    export_run(fly_run, tmp_path, ["geojson"])
    data = _strict(tmp_path / "paths.geojson")
    flown, planned = data["features"][1], data["features"][2]
    with (fly_run / "flight.csv").open(newline="") as f:
        flight = [r for r in csv.DictReader(f) if r["event"] == "photo"]
    for pos, fpos, row in zip(planned["geometry"]["coordinates"], flown["geometry"]["coordinates"],
                              flight, strict=True):  # fmt: skip
        want = (float(row["target_north_m"]), float(row["target_east_m"]))
        assert math.dist(_ned(*pos), want) < 2e-3
        # The flown line is the telemetry pose, which fly wrote as degrees itself.
        assert fpos == [pytest.approx(float(row["lon_deg"]), abs=2e-8),
                        pytest.approx(float(row["lat_deg"]), abs=2e-8)]  # fmt: skip
    assert planned["properties"]["altitudes_m"] == [float(r["target_altitude_m"]) for r in flight]


def test_a_single_photo_has_no_line(sim_run, tmp_path):
    export_run(sim_run("mission.steps=0"), tmp_path, ["geojson"])
    kinds = [f["properties"]["kind"] for f in _strict(tmp_path / "paths.geojson")["features"]]
    assert kinds == ["field", "photo"]
