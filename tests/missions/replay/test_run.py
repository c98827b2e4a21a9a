"""Replay through the mission loop: a fly run reproduced bit for bit, re-processed under
other settings, real logs replayed, a log that stops early replayed as far as it goes."""

import csv
import json

import numpy as np
import pytest

from missions.cli import main
from missions.replay.plan import plan_replay
from missions.replay.run import run_replay


def _rows(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _same_beliefs(a, b):
    with np.load(a / "belief_final.npz") as x, np.load(b / "belief_final.npz") as y:
        assert sorted(x.files) == sorted(y.files)
        for k in x.files:
            np.testing.assert_array_equal(x[k], y[k], err_msg=k)


@pytest.mark.parametrize(
    ("backend", "uavs", "sharing"),
    [("mavsdk", 1, "none"), ("pymavlink", 1, "none"), ("mavsdk", 2, "bm"), ("pymavlink", 2, "bm")],
)
def test_replaying_a_fly_run_folder_gives_its_beliefs_bit_for_bit(
    flown, tmp_path, run_files, backend, uavs, sharing
):
    live = flown(backend, uavs, sharing)
    out = tmp_path / "replayed"
    assert main(["replay", str(live), "--out", str(out)]) == 0
    assert run_files | {"replay.json"} <= {p.name for p in out.iterdir()}
    _same_beliefs(live, out)
    assert _rows(live / "metrics.csv") == _rows(out / "metrics.csv")
    assert _rows(live / "trajectory.csv") == _rows(out / "trajectory.csv")
    a, b = (json.loads((d / "summary.json").read_text()) for d in (live, out))
    assert a["final"] == b["final"] and a["final_exact"] == b["final_exact"]
    replay = json.loads((out / "replay.json").read_text())
    assert replay["kind"] == "run folder" and replay["complete"] is True
    assert replay["photos"] == 5 * uavs and len(replay["logs"]) == uavs
    # the planner, fed the same photos, chose every pose the flight flew
    assert replay["decisions"] == {"as_flown": 5 * uavs, "total": 5 * uavs}


def test_a_fly_run_re_processed_with_another_mapping_keeps_the_flight(flown, tmp_path):
    live = flown("pymavlink", 2, "bm")
    out = tmp_path / "evidence"
    code = main(["replay", str(live), "--out", str(out), "--no-plots",
                 "--set", "mapping.lbp=evidence", "--set", "team.fusion=log_odds"])  # fmt: skip
    assert code == 0
    cfg = (out / "config.resolved.toml").read_text()
    assert 'lbp = "evidence"' in cfg and 'fusion = "log_odds"' in cfg
    # the same photos from the same poses...
    pose = ["step", "uav", "north_m", "east_m", "altitude_m"]
    flown_rows = [{k: r[k] for k in pose} for r in _rows(live / "trajectory.csv")]
    assert [{k: r[k] for k in pose} for r in _rows(out / "trajectory.csv")] == flown_rows
    # ...made into other beliefs
    with np.load(live / "belief_final.npz") as x, np.load(out / "belief_final.npz") as y:
        assert not np.array_equal(x["belief"], y["belief"])
        np.testing.assert_array_equal(x["observed"], y["observed"])


def test_a_run_folder_whose_log_stops_early_is_replayed_up_to_there(flown, copy_of, tmp_path):
    folder = copy_of(flown("pymavlink", 2, "bm"), tmp_path / "cut")
    tlog = folder / "flight_1.tlog"
    data = tlog.read_bytes()
    tlog.write_bytes(data[: len(data) // 2 + 3])  # mid-record, in the middle of the flight
    out = tmp_path / "replayed"
    assert main(["replay", str(folder), "--out", str(out), "--no-plots"]) == 1
    replay = json.loads((out / "replay.json").read_text())
    assert replay["complete"] is False and replay["missing"]["uav"] == 1
    step = replay["missing"]["step"]
    assert 0 < step <= 4
    assert any("ends mid-record" in w for w in replay["logs"][1]["warnings"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["steps"] == step - 1
    assert len(_rows(out / "metrics.csv")) == step * 3  # (2 UAVs + the team) per step done
    assert (out / "belief_final.npz").is_file()


@pytest.mark.parametrize(
    ("name", "args", "photos"),
    [
        ("arducopter-sitl-survey.tlog", [], 11),
        ("arducopter-sitl-survey.BIN", [], 11),
        # a quadrotor that barely leaves the ground, over a field 20 m below it
        ("px4-sample.ulg", ["--observe", "every:1", "--set", "field.origin_alt_amsl_m=44"], 6),
        # a plane on its runway: a photo every 0.2 s, over a field 20 m below it
        ("arduplane-sample.BIN", ["--observe", "every:0.2", "--set",
                                  "field.origin_alt_amsl_m=564.6"], 5),
    ],
)  # fmt: skip
def test_each_shipped_log_replays_into_a_complete_run_folder(
    shipped_log, tmp_path, run_files, name, args, photos
):
    out = tmp_path / "run"
    assert main(["replay", str(shipped_log(name)), "--out", str(out), *args]) == 0
    assert run_files | {"replay.json"} <= {p.name for p in out.iterdir()}
    replay = json.loads((out / "replay.json").read_text())
    assert replay["complete"] is True and replay["photos"] == photos
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == photos - 1 and summary["interrupted"] is False
    assert len(_rows(out / "trajectory.csv")) == photos


def test_replay_is_pinned_the_same_log_and_seed_give_the_same_numbers(shipped_log, tmp_path):
    log = shipped_log("arducopter-sitl-survey.tlog")
    a = run_replay(plan_replay(log), tmp_path / "a", plots=False)
    b = run_replay(plan_replay(log), tmp_path / "b", plots=False)
    assert a["final"] == b["final"]
    _same_beliefs(tmp_path / "a", tmp_path / "b")
    c = run_replay(plan_replay(log, overrides=["mission.seed=1"]), tmp_path / "c", plots=False)
    assert c["final"]["mse"] != a["final"]["mse"]  # another camera noise draw


def test_replay_refuses_to_write_into_the_flight_it_replays(flown, tmp_path, capsys):
    live = flown("pymavlink")
    assert main(["replay", str(live), "--out", str(live), "--overwrite"]) == 2
    assert "is where the replayed flight's files are" in capsys.readouterr().err
