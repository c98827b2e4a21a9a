"""``uavsense replay`` on bad logs: one clear line, partial outputs where the log was
partly readable, and never a hang."""

import json
import random
import re
import subprocess
import sys
import time

import pytest

from mavlink_bridge.dialect import mav
from mavlink_bridge.logs.tlog import TlogWriter
from missions.cli import main


def _replay(*args, timeout_s=60.0):
    """The command in a process of its own, as a user runs it (bounded in time)."""
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "missions.cli", "replay", *map(str, args)],
                       capture_output=True, text=True, timeout=timeout_s)  # fmt: skip
    return p, time.monotonic() - t0


def _bad_logs(tmp_path, shipped_log):
    survey = shipped_log("arducopter-sitl-survey.tlog").read_bytes()
    logs = {
        "empty.tlog": b"",
        "random.tlog": random.Random(1).randbytes(200_000),
        "no-position.tlog": b"",
    }
    for name, data in logs.items():
        (tmp_path / name).write_bytes(data)
    m = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    w = TlogWriter(tmp_path / "no-position.tlog")
    for k in range(50):
        w.write(m.heartbeat_encode(2, 3, 0, 0, 3).pack(m), 1_700_000_000 + k)
        w.write(m.sys_status_encode(0, 0, 0, 500, 12000, -1, 90, 0, 0, 0, 0, 0, 0).pack(m),
                1_700_000_000 + k)  # fmt: skip
    w.close()
    (tmp_path / "truncated.tlog").write_bytes(survey[: len(survey) * 2 // 3 + 5])
    noise = random.Random(2).randbytes(300_000)
    (tmp_path / "garbled.tlog").write_bytes(survey[:400_000] + noise + survey[700_000:])
    (tmp_path / "renamed.tlog").write_bytes(shipped_log("arducopter-sitl-survey.BIN").read_bytes())
    return tmp_path


@pytest.mark.parametrize(
    ("name", "says"),
    [
        ("empty.tlog", r"empty\.tlog: is empty \(0 bytes\)"),
        ("random.tlog", "is not a flight log this tool reads: its first bytes"),
        ("no-position.tlog", "holds no position of the vehicle \\(read 100 records, 4000 of "
                             "4000 bytes; message types: HEARTBEAT, SYS_STATUS\\)"),
    ],
)  # fmt: skip
def test_a_log_with_nothing_to_replay_is_one_clear_line(tmp_path, shipped_log, name, says):
    folder = _bad_logs(tmp_path, shipped_log)
    p, took_s = _replay(folder / name, "--out", tmp_path / "out")
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and p.stderr.startswith("uavsense: error: ")
    assert "Traceback" not in p.stderr
    assert re.search(says, p.stderr), p.stderr
    assert not (tmp_path / "out").exists()  # nothing written: nothing was readable
    assert took_s < 30


@pytest.mark.parametrize(
    ("name", "warning", "photos"),
    [
        ("truncated.tlog", r"the log ends mid-record at byte 799844 of 799856", 8),
        ("garbled.tlog", r"\d{6} bytes that are no record were skipped", 7),
        ("renamed.tlog", r"named \.tlog but holds a dataflash log: read as such", 11),
    ],
)
def test_a_damaged_log_replays_what_was_readable_and_says_what_was_not(
    tmp_path, shipped_log, run_files, name, warning, photos
):
    folder = _bad_logs(tmp_path, shipped_log)
    out = tmp_path / "out"
    p, took_s = _replay(folder / name, "--out", out, "--no-plots")
    assert p.returncode == 0, p.stderr
    assert re.search(f"  warning: {warning}", p.stdout), p.stdout
    replay = json.loads((out / "replay.json").read_text())
    assert replay["photos"] == photos and replay["complete"] is True
    assert any(re.search(warning, w) for w in replay["logs"][0]["warnings"])
    expected = {f for f in run_files if not f.endswith(".png")} | {"replay.json"}
    assert expected <= {p.name for p in out.iterdir()}
    assert took_s < 30


def test_the_command_says_what_it_read_and_where_the_folder_is(shipped_log, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["replay", str(shipped_log("arducopter-sitl-survey.tlog")), "--out", str(out),
                 "--terrain", "synthetic", "--no-plots"]) == 0  # fmt: skip
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "arducopter-sitl-survey.tlog: tlog, 233.4 s, 1155 samples, 7 gaps, 11 photos"
    assert lines[1] == (
        "11 photos by hover (slower than 0.3 m/s for 0.5 s); field frame from the log home "
        "(40.1913504, -8.4151296, 60.10 m AMSL)"
    )
    assert lines[2].startswith("arducopter-sitl-survey: 10 steps replayed, entropy ")
    assert lines[-1] == f"run folder: {out}"


def test_bad_options_are_one_clear_line(shipped_log, tmp_path, capsys):
    log = str(shipped_log("px4-sample.ulg"))
    for args, says in [
        (["--observe", "often"], "--observe 'often': must be one of markers, camera"),
        (["--terrain", str(tmp_path / "no.tif")], "no such image file"),
        (["--live", "--speed", "0"], "speed = 0.0: must be a positive number"),
        (["--live", "--to", "carrier-pigeon"], "connection URL 'carrier-pigeon'"),
    ]:
        assert main(["replay", log, "--out", str(tmp_path / "o"), *args]) == 2
        err = capsys.readouterr().err
        assert says in err and err.startswith("uavsense: error: "), err
