"""Replay through the mission loop: a fly run reproduced bit for bit, re-processed under
other settings, real logs replayed, a log that stops early replayed as far as it goes."""

import csv
import json
import os
import signal

import numpy as np
import pytest

from missions.cli import main
from missions.replay.plan import plan_replay
from missions.replay.run import run_replay
from missions.signals import StopSignals


def _rows(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _record_after(tlog: bytes, offset: int) -> int:
    """Where the first .tlog record at or after ``offset`` starts."""
    at = 0
    while at < offset:
        magic, length = tlog[at + 8], tlog[at + 9]
        at += 8 + (12 + length + (13 if tlog[at + 10] & 1 else 0) if magic == 0xFD else 8 + length)
    return at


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
    tlog.write_bytes(data[: _record_after(data, len(data) // 2) + 5])  # mid-record, mid-flight
    out = tmp_path / "replayed"
    assert main(["replay", str(folder), "--out", str(out), "--no-plots"]) == 1
    replay = json.loads((out / "replay.json").read_text())
    assert replay["complete"] is False and replay["missing"]["uav"] == 1
    step = replay["missing"]["step"]
    assert 0 < step <= 4
    assert any("ends mid-record" in w for w in replay["logs"][1]["warnings"]), replay["logs"]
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


def test_ctrl_c_mid_replay_keeps_the_steps_done(shipped_log, tmp_path):
    plan = plan_replay(shipped_log("arducopter-sitl-survey.BIN"))
    stop = StopSignals()

    def progress(step, total):
        if step == 3:
            os.kill(os.getpid(), signal.SIGINT)  # as a user's Ctrl-C

    out = tmp_path / "run"
    with stop.installed(), pytest.raises(KeyboardInterrupt):
        run_replay(plan, out, plots=False, progress=progress, stop=stop)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["steps"] == 3
    assert len(_rows(out / "metrics.csv")) == 4
    replay = json.loads((out / "replay.json").read_text())
    assert replay["complete"] is False and replay["decisions"]["total"] == 4


def test_ctrl_c_during_the_last_step_leaves_the_replay_complete(shipped_log, tmp_path):
    plan = plan_replay(shipped_log("arducopter-sitl-survey.BIN"))
    stop = StopSignals()

    def progress(step, total):
        if step == total:
            os.kill(os.getpid(), signal.SIGINT)

    out = tmp_path / "run"
    with stop.installed():
        summary = run_replay(plan, out, plots=False, progress=progress, stop=stop)
    assert stop.requested
    assert summary["interrupted"] is False and summary["steps"] == plan.config.mission.steps
    assert json.loads((out / "replay.json").read_text())["complete"] is True


def test_a_run_folder_with_a_uav_that_has_no_first_photo_is_refused(flown, copy_of, tmp_path,
                                                                   capsys):  # fmt: skip
    folder = copy_of(flown("pymavlink", 2, "bm"), tmp_path / "cut")
    tlog = folder / "flight_1.tlog"
    tlog.write_bytes(tlog.read_bytes()[:3000])  # before its first photo
    assert main(["replay", str(folder), "--out", str(tmp_path / "o")]) == 2
    assert "no photo marker of UAV 1 at step 0" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "override", ["lattice.horizontal=3", "team.uavs=1", "field.size_m=80", "field.origin_lat_deg=1"]
)
def test_a_run_folder_keeps_what_its_flight_fixed(flown, tmp_path, capsys, override):
    live = flown("pymavlink", 2, "bm")
    assert main(["replay", str(live), "--out", str(tmp_path / "o"), "--set", override]) == 2
    err = capsys.readouterr().err
    assert f"--set {override.split('=')[0]}: the flight of" in err and "fixed it" in err


def test_one_marked_log_replays_in_its_missions_frame(flown, copy_of, tmp_path, capsys):
    live = flown("pymavlink")
    out = tmp_path / "one"
    assert main(["replay", str(live / "flight_0.tlog"), "--out", str(out), "--no-plots"]) == 0
    replay = json.loads((out / "replay.json").read_text())
    assert replay["rule"] == "markers" and replay["anchor"]["from"] == "mission"
    _same_beliefs(live, out)  # one UAV: the same photos, poses and noise
    alone = tmp_path / "alone.tlog"
    alone.write_bytes((live / "flight_0.tlog").read_bytes())
    assert main(["replay", str(alone), "--out", str(tmp_path / "o2")]) == 2
    assert "give that mission (--mission" in capsys.readouterr().err
    assert main(["replay", str(alone), "--mission", str(live / "config.resolved.toml"),
                 "--out", str(tmp_path / "o3"), "--no-plots"]) == 0  # fmt: skip
    _same_beliefs(live, tmp_path / "o3")


def test_a_stop_while_the_logs_are_read_ends_before_anything_is_written(shipped_log):
    with pytest.raises(KeyboardInterrupt):
        plan_replay(shipped_log("arducopter-sitl-survey.tlog"), stop=lambda: True)
