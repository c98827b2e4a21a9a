"""``uavsense replay`` on bad logs: one clear line, partial outputs where the log was
partly readable, and never a hang."""

import json
import random
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from mavlink_bridge.dialect import mav, mavlink2_connection
from mavlink_bridge.logs.tlog import TlogWriter
from mavlink_bridge.playback import Playback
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


def _heard_positions(lis, proc, timeout_s=30.0):
    n, t_end = 0, time.monotonic() + timeout_s
    while proc.poll() is None and time.monotonic() < t_end:
        m = lis.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=0.1)
        n += m is not None
    return n


def test_live_sends_the_log_to_a_port_and_says_what_it_sent(shipped_log, free_udp_port):
    port = free_udp_port()
    lis = mavlink2_connection(f"udpin:127.0.0.1:{port}")
    cmd = [sys.executable, "-m", "missions.cli", "replay",
           str(shipped_log("arducopter-sitl-survey.BIN")), "--live", "--speed", "10",
           "--start-s", "60", "--duration-s", "10", "--to", f"udpout:127.0.0.1:{port}"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        heard = _heard_positions(lis, proc)
        out, err = proc.communicate(timeout=30)
    finally:
        lis.close()
    assert proc.returncode == 0, err
    assert heard > 40  # 10 s of a 10 Hz POS at 10x
    first, last = out.strip().splitlines()
    assert first.startswith("re-publishing ") and "(dataflash)" in first and "at 10x" in first
    sent = re.fullmatch(r"sent \d+ packets: ([\d.]+) s of log in ([\d.]+) s, 0 commands "
                        r"refused", last)  # fmt: skip
    assert sent, last
    log_s, wall_s = (float(x) for x in sent.groups())
    assert 9.5 <= log_s <= 10.0 and log_s / wall_s == pytest.approx(10.0, rel=0.15)


def test_ctrl_c_ends_a_live_re_publication_at_once(shipped_log, free_udp_port):
    cmd = [sys.executable, "-m", "missions.cli", "replay",
           str(shipped_log("arducopter-sitl-survey.tlog")), "--live",
           "--to", f"udpout:127.0.0.1:{free_udp_port()}"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    assert proc.stdout.readline().startswith("re-publishing ")
    time.sleep(1.0)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=10)
    assert time.monotonic() - t0 < 2.0
    assert proc.returncode == 130 and out.startswith("sent ")


def test_uavsense_doctor_sees_the_re_published_vehicle(shipped_log, free_udp_port, capsys):
    port = free_udp_port()
    playback = Playback(shipped_log("arducopter-sitl-survey.tlog"),
                        f"udpout:127.0.0.1:{port}", speed=2.0, start_s=100.0,
                        duration_s=12.0)  # fmt: skip
    runner = threading.Thread(target=playback.run)
    runner.start()
    try:
        main(["doctor", f"udpin://127.0.0.1:{port}", "--listen-s", "2"])
    finally:
        runner.join()
    out = capsys.readouterr().out
    assert "autopilot: system 1, ardupilot, mode GUIDED, armed" in out, out
    assert "home: 40.19135" in out and "MISSING" not in out, out  # the log's home, asked for


@pytest.mark.parametrize("name", ["fmt.BIN", "damaged.ulg"])
def test_a_damaged_bin_or_ulg_is_a_clear_line_or_a_warning(tmp_path, shipped_log, name):
    if name == "fmt.BIN":  # a format record, then noise: DFReader's own bare Exception
        data = b"\xa3\x95\x80" + random.Random(3).randbytes(5000)
    else:
        data = bytearray(shipped_log("px4-sample.ulg").read_bytes())
        data[300_000:303_000] = random.Random(0).randbytes(3000)
    (tmp_path / name).write_bytes(bytes(data))
    p, took_s = _replay(tmp_path / name, "--out", tmp_path / "out", "--no-plots",
                        "--observe", "every:1", "--set", "field.origin_alt_amsl_m=44")  # fmt: skip
    assert "Traceback" not in p.stderr and took_s < 30
    if name == "fmt.BIN":
        assert p.returncode == 2 and p.stderr.count("\n") == 1
        assert "holds no position" in p.stderr and "Unsupported format char" in p.stderr
    else:
        assert p.returncode == 0, p.stderr
        assert "warning: pyulog found the file corrupt: read what it could" in p.stdout


def test_live_with_nothing_to_send_says_so(shipped_log, free_udp_port, capsys):
    log = str(shipped_log("arducopter-sitl-survey.tlog"))
    to = f"udpout:127.0.0.1:{free_udp_port()}"
    assert main(["replay", log, "--live", "--sysid", "7", "--to", to]) == 2
    err = capsys.readouterr().err
    assert "has nothing to send" in err and "(vehicles heard: 1)" in err, err
    assert main(["replay", log, "--live", "--duration-s", "0", "--to", to]) == 2
    assert "must be positive" in capsys.readouterr().err
