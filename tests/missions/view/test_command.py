"""``uavsense view`` and ``--view`` through the command line: refusals before anything
runs, the animation export, and a replay served live."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
import urllib.request

import pytest
from PIL import Image

from missions.config import MissionError
from missions.view.live import ViewProcess
from missions.view.options import ViewOptions
from tests.missions.view.test_browser import QUICKSTART, _start, _stop


def test_a_public_host_is_refused_before_the_run_starts(tmp_path, uavsense):
    out = tmp_path / "never"
    res = uavsense("sim", QUICKSTART, "--view", "--host", "0.0.0.0", "--out", str(out))
    assert res.returncode == 2
    assert "uavsense: error: --host 0.0.0.0: not a loopback address" in res.stderr
    assert "--allow-remote" in res.stderr and not out.exists()


def test_view_of_a_folder_that_is_no_run(tmp_path, uavsense):
    res = uavsense("view", str(tmp_path))
    assert res.returncode == 2 and "not a run folder" in res.stderr
    res = uavsense("view", str(tmp_path / "nowhere"))
    assert res.returncode == 2 and "no such folder" in res.stderr


def test_replay_live_and_view_do_not_go_together(uavsense, shipped_log):
    logs = sorted(p for p in shipped_log("README.md").parent.iterdir() if p.suffix == ".tlog")
    res = uavsense("replay", str(logs[0]), "--live", "--view")
    assert res.returncode == 2 and "--live --view" in res.stderr


def test_export_writes_an_animation_of_every_step(team_run, tmp_path, uavsense):
    out, maps, _ = team_run
    gif = tmp_path / "team.gif"
    res = uavsense("view", str(out), "--export", str(gif), "--fps", "5")
    assert res.returncode == 0, res.stderr
    assert f"{gif}: {len(maps)} frames" in res.stdout
    with Image.open(gif) as im:
        assert im.n_frames == len(maps)
        assert im.info["duration"] == 200
    res = uavsense("view", str(out), "--export", str(tmp_path / "team.avi"))
    assert res.returncode == 2 and "give a .gif or .mp4 file" in res.stderr


def test_view_serves_a_finished_run_until_ctrl_c(team_run):
    proc = subprocess.Popen(
        [sys.executable, "-m", "missions.cli", "view", str(team_run[0]), "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()
    assert line.startswith("view: http://127.0.0.1:"), line
    url = line.split()[1]
    with urllib.request.urlopen(url + "api/meta", timeout=10) as r:
        assert b'"steps_done": 12' in r.read()
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=30)
    assert proc.returncode == 0


def test_a_replay_is_served_live_and_lingers(tmp_path, team_run):
    """replay of a run folder with --view: the page's server follows it, then stays."""
    flown = tmp_path / "flown"
    # A finished fly run folder is what replay re-processes bit for bit; a sim folder
    # is not one, so fly a tiny mission on the stubs first.
    fly = subprocess.run(
        [sys.executable, "-m", "missions.cli", "fly", QUICKSTART, "--out", str(flown),
         "--no-plots", "--set", "mission.steps=4", "--set", "field.cells=80"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert fly.returncode == 0, fly.stderr
    proc, url = _start("replay", str(flown), out=tmp_path / "replayed")
    deadline = time.monotonic() + 30
    meta = {}
    while time.monotonic() < deadline:
        with urllib.request.urlopen(url + "api/meta", timeout=10) as r:
            meta = json.loads(r.read())
        if meta["complete"]:
            break
        time.sleep(0.2)
    assert meta["complete"] and meta["steps_done"] == 4 and meta["tool"] == "uavsense replay"
    rest = _stop(proc)
    assert "steps replayed" in rest and "run done; the view stays at" in rest


def test_a_taken_port_is_refused_before_the_run_starts(tmp_path, uavsense):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        out = tmp_path / "never"
        res = uavsense("sim", QUICKSTART, "--view", "--port", str(port), "--out", str(out))
    assert res.returncode == 2, res.stderr
    assert f"--port {port}: cannot listen on 127.0.0.1" in res.stderr and "--port 0" in res.stderr
    assert not out.exists()


def test_the_view_ends_with_a_mission_that_is_killed(tmp_path):
    """No server is left behind by a mission killed without any clean-up."""
    proc, url = _start("sim", QUICKSTART, "--set", "field.cells=80", "--pace", "5",
                       out=tmp_path / "killed")  # fmt: skip
    with urllib.request.urlopen(url + "api/meta", timeout=10) as r:
        assert r.status == 200
    proc.kill()
    proc.communicate(timeout=30)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            urllib.request.urlopen(url + "api/meta", timeout=1).close()
        except OSError:
            break  # refused: the server is gone
        time.sleep(0.2)
    else:
        raise AssertionError(f"the view at {url} outlived its mission")


def test_a_view_process_that_cannot_start_says_why(tmp_path):
    with pytest.raises(MissionError, match=r"the view's server did not start: .*not a run folder"):
        ViewProcess(ViewOptions(port=0)).start(tmp_path)
