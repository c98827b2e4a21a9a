"""Reading a run folder: its mission, photos and beliefs, and what is wrong with one."""

import csv
import json

import numpy as np
import pytest

from missions.config import MissionError
from missions.export.run import load_run, read_beliefs, read_trajectory


def test_a_sim_run_reads_back_as_written(sim_run):
    folder = sim_run()
    run = load_run(folder)
    assert run.uavs == 1 and run.cells == 400 and run.size_m == 50.0
    assert (run.anchor.lat_deg, run.anchor.lon_deg, run.anchor.alt_amsl_m) == (
        47.397742, 8.545594, 488.0)  # fmt: skip
    photos = read_trajectory(run)
    with (folder / "trajectory.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(p.step, p.uav) for p in photos] == [(int(r["step"]), int(r["uav"])) for r in rows]
    assert [p.altitude_m for p in photos] == [float(r["altitude_m"]) for r in rows]
    assert [(p.north_index, p.east_index, p.level) for p in photos][-1] == (0, 5, 3)
    beliefs = read_beliefs(run)
    with np.load(folder / "belief_final.npz") as d:
        assert np.array_equal(beliefs.belief, d["belief"])
        assert np.array_equal(beliefs.truth, d["truth"])
    assert beliefs.truth_from == "belief_final.npz"


def test_a_team_trajectory_is_in_step_then_uav_order(sim_run):
    run = load_run(sim_run("team.uavs=3", "field.cells=80"))
    photos = read_trajectory(run)
    assert [(p.step, p.uav) for p in photos] == [(s, u) for s in range(9) for u in range(3)]


def test_truth_is_rebuilt_from_the_mission_when_the_archive_lacks_it(sim_run, copy_of):
    folder = copy_of(sim_run())
    with np.load(folder / "belief_final.npz") as d:
        truth, belief = d["truth"], d["belief"]
    np.savez_compressed(folder / "belief_final.npz", belief=belief)
    beliefs = read_beliefs(load_run(folder))
    assert beliefs.truth_from == "config.resolved.toml"
    assert np.array_equal(beliefs.truth, truth)


def test_a_moved_folder_whose_terrain_image_is_gone_still_exports(sim_run, copy_of):
    folder = copy_of(sim_run())
    resolved = folder / "config.resolved.toml"
    text = resolved.read_text().replace('terrain = "synthetic"', 'terrain = "image"')
    resolved.write_text(text.replace('image = ""', 'image = "/nowhere/field.tif"'))
    run = load_run(folder)
    assert not run.terrain_rebuildable and run.cells == 400
    assert read_beliefs(run).truth_from == "belief_final.npz"
    with np.load(folder / "belief_final.npz") as d:
        np.savez_compressed(folder / "belief_final.npz", belief=d["belief"])
    with pytest.raises(MissionError, match=r"no 'truth' array.*field\.image.*/nowhere"):
        read_beliefs(load_run(folder))


def test_not_a_run_folder(tmp_path):
    with pytest.raises(MissionError, match="no such run folder"):
        load_run(tmp_path / "missing")
    with pytest.raises(MissionError, match=r"not a run folder \(no config\.resolved\.toml\)"):
        load_run(tmp_path)
    (tmp_path / "experiment.json").write_text(json.dumps({"conditions": ["base"]}))
    with pytest.raises(MissionError, match="an experiment folder; export one of its run"):
        load_run(tmp_path)


def test_a_bad_mission_names_its_key(sim_run, copy_of):
    folder = copy_of(sim_run())
    resolved = folder / "config.resolved.toml"
    resolved.write_text(resolved.read_text().replace("fov_deg = 30.0", "fov_deg = -30.0"))
    with pytest.raises(MissionError, match=r"sensor\.fov_deg = -30\.0"):
        load_run(folder)


def test_trajectory_errors_name_the_file_and_the_fix(sim_run, copy_of):
    folder = copy_of(sim_run())
    run = load_run(folder)
    path = folder / "trajectory.csv"
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], lines[1].replace("5.412658773652742", "x")]) + "\n")
    with pytest.raises(MissionError, match=r"trajectory\.csv, line 2: column altitude_m = 'x'"):
        read_trajectory(run)
    path.write_text(lines[0].replace(",level", "") + "\n")
    with pytest.raises(MissionError, match=r"trajectory\.csv: no column level"):
        read_trajectory(run)
    path.write_text(lines[0] + "\n")
    with pytest.raises(MissionError, match="no photo rows"):
        read_trajectory(run)
    path.write_text("\n".join([lines[0], "0,1" + lines[1][3:]]) + "\n")
    with pytest.raises(MissionError, match=r"UAV 1 at step 0, but the mission has team\.uavs = 1"):
        read_trajectory(run)
    path.unlink()
    with pytest.raises(MissionError, match=r"trajectory\.csv: missing; .*--geotiff alone"):
        read_trajectory(run)


def test_belief_errors_name_the_file(sim_run, copy_of):
    folder = copy_of(sim_run())
    run = load_run(folder)
    np.savez_compressed(folder / "belief_final.npz", belief=np.zeros((1, 80, 80)))
    with pytest.raises(MissionError, match=r"'belief' is 1x80x80, expected .*\(1, 400, 400\)"):
        read_beliefs(run)
    (folder / "belief_final.npz").write_bytes(b"not a zip")
    with pytest.raises(MissionError, match=r"belief_final\.npz: not a NumPy archive"):
        read_beliefs(run)
    (folder / "belief_final.npz").unlink()
    with pytest.raises(MissionError, match=r"belief_final\.npz: missing .*GeoTIFFs need it"):
        read_beliefs(run)
