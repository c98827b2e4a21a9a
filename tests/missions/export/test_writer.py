"""Which files an export writes, where, and what it does when an input is missing."""

import sys

import pytest

from missions.cli import main
from missions.config import MissionError
from missions.export.writer import export_run

ALL_ONE_UAV = ["belief.tif", "paths.geojson", "truth.tif", "uav0.plan", "uav0.waypoints"]


def _names(folder):
    return sorted(p.name for p in folder.iterdir())


def test_everything_into_run_export_by_default(sim_run, copy_of):
    folder = copy_of(sim_run())
    result = export_run(folder)
    assert result.out_dir == folder / "export" and result.notes == ()
    assert _names(folder / "export") == ALL_ONE_UAV
    assert sorted(p.name for p in result.files) == ALL_ONE_UAV
    again = export_run(folder)  # a second export replaces the first, leaving no temp files
    assert _names(folder / "export") == ALL_ONE_UAV and len(again.files) == 5


def test_only_the_formats_named(sim_run, tmp_path):
    export_run(sim_run("team.uavs=2", "field.cells=80"), tmp_path, ["waypoints", "geojson"])
    assert _names(tmp_path) == ["paths.geojson", "uav0.waypoints", "uav1.waypoints"]
    with pytest.raises(MissionError, match="export format 'kml': one of geotiff, geojson"):
        export_run(sim_run(), tmp_path, ["kml"])
    with pytest.raises(MissionError, match="--autopilot 'apm'"):
        export_run(sim_run(), tmp_path, autopilot="apm")


def test_a_run_without_trajectory_still_gives_its_geotiffs(sim_run, copy_of, tmp_path):
    pytest.importorskip("rasterio")
    folder = copy_of(sim_run())
    (folder / "trajectory.csv").unlink()
    result = export_run(folder, tmp_path / "all")
    assert _names(tmp_path / "all") == ["belief.tif", "truth.tif"]
    assert len(result.notes) == 1 and "geojson, plan, waypoints left out" in result.notes[0]
    with pytest.raises(MissionError, match=r"trajectory\.csv: missing"):
        export_run(folder, tmp_path / "named", ["geotiff", "plan"])
    assert not (tmp_path / "named").exists()  # nothing is written before every input is read


def test_a_run_with_nothing_to_export_fails(sim_run, copy_of):
    pytest.importorskip("rasterio")
    folder = copy_of(sim_run())
    (folder / "trajectory.csv").unlink()
    (folder / "belief_final.npz").unlink()
    with pytest.raises(MissionError, match=r"belief_final\.npz: missing"):
        export_run(folder)


def test_without_rasterio_the_geotiffs_say_how_to_install_it(sim_run, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "rasterio", None)  # import rasterio raises ImportError
    with pytest.raises(MissionError, match=r"needs rasterio.*pip install 'uavsense\[geo\]'"):
        export_run(sim_run(), tmp_path / "named", ["geotiff"])
    result = export_run(sim_run(), tmp_path / "all")
    assert _names(tmp_path / "all") == ["paths.geojson", "uav0.plan", "uav0.waypoints"]
    assert "GeoTIFFs left out" in result.notes[0] and "uavsense[geo]" in result.notes[0]


def test_a_fly_run_exports_everything(fly_run, tmp_path):
    pytest.importorskip("rasterio")
    result = export_run(fly_run, tmp_path)
    assert _names(tmp_path) == ALL_ONE_UAV and result.notes == ()


def test_a_replay_of_a_fly_run_exports_the_same_missions(fly_run, tmp_path):
    replayed = tmp_path / "replay"
    assert main(["replay", str(fly_run), "--out", str(replayed), "--no-plots"]) == 0
    export_run(fly_run, tmp_path / "fly", ["plan", "waypoints", "geojson"])
    export_run(replayed, tmp_path / "replay-export", ["plan", "waypoints", "geojson"])
    for name in ("uav0.plan", "uav0.waypoints"):
        assert (tmp_path / "fly" / name).read_text() == (
            tmp_path / "replay-export" / name).read_text()  # fmt: skip
