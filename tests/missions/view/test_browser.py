"""The view in a real browser: Debian's Chromium, headless, driven by Playwright.

A finished run (slider, pixels, curves), a live ``sim --view`` (the counter advances,
the maps change, a page that leaves and comes back), and a ``fly --view`` on stub
vehicles (the vehicle panel). Screenshots are kept in the artefacts folder.
"""

from __future__ import annotations

import csv
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from missions.belief_steps import BeliefHistory
from missions.config import parse_mission
from missions.sim import run_sim
from missions.view import palette
from missions.view.live import ViewThread
from missions.view.options import ViewOptions

ROOT = Path(__file__).resolve().parents[3]
QUICKSTART = str(ROOT / "missions/configs/quickstart.toml")

PIXELS = """(id) => {
  const c = document.getElementById(id);
  return Array.from(c.getContext("2d").getImageData(0, 0, c.width, c.height).data);
}"""


def canvas_rgb(page, canvas_id: str, shape: tuple[int, int]) -> np.ndarray:
    rgba = np.array(page.evaluate(PIXELS, canvas_id), np.uint8).reshape(*shape, 4)
    assert (rgba[..., 3] == 255).all()
    return rgba[..., :3]


def shown(page, step: int) -> None:
    page.wait_for_function(f"window.uavsenseView.shown === {step}", timeout=15_000)


@pytest.fixture
def page(browser):
    context = browser.new_context(viewport={"width": 1400, "height": 1100})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    requests: list[str] = []
    page.on("request", lambda r: requests.append(r.url))
    yield page
    context.close()
    assert errors == [], errors  # no script error on the page
    # Offline: everything the page loads comes from our server on loopback.
    assert requests and all(re.match(r"(http|ws)://127\.0\.0\.1:\d+/", u) for u in requests)


def test_a_finished_run_scrubs_step_by_step(page, team_run, artifacts):
    out, maps, _ = team_run
    thread = ViewThread(ViewOptions(port=0))
    url = thread.start(out)
    try:
        page.goto(url)
        shown(page, 12)
        assert page.text_content("#step") == "12"
        assert page.text_content("#done") == "13"
        for uav in (0, 1):
            np.testing.assert_array_equal(
                canvas_rgb(page, f"map-{uav}", (80, 80)), palette.colour(maps[12][uav])
            )
        # The slider moved to step 5 shows step 5's maps.
        page.evaluate(
            "s => { const e = document.getElementById(s); e.value = '5';"
            " e.dispatchEvent(new Event('input')); }",
            "slider",
        )
        shown(page, 5)
        assert page.text_content("#step") == "5"
        history = BeliefHistory(out / "belief_steps.bin")
        np.testing.assert_array_equal(
            canvas_rgb(page, "map-truth", (80, 80)), palette.colour(history.truth)
        )
        history.close()
        for uav in (0, 1):
            np.testing.assert_array_equal(
                canvas_rgb(page, f"map-{uav}", (80, 80)), palette.colour(maps[5][uav])
            )
        assert "altitude" in page.text_content("#title-1")
        # The curves carry the run's numbers, and are drawn.
        with open(out / "metrics.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        for key in ("entropy", "mse", "coverage", "altitude_m"):
            lines = page.evaluate(f"series('{key}')")
            assert [line["label"] for line in lines] == ["team", "UAV 0", "UAV 1"]
            for line, uav in zip(lines, ("-1", "0", "1"), strict=True):
                want = [float(r[key]) for r in rows if r["uav"] == uav]
                assert line["values"] == want, key
        team = page.evaluate("series('misalignment')")
        assert team[0]["values"] == [float(r["misalignment"]) for r in rows if r["uav"] == "-1"]
        chart = np.array(page.evaluate(PIXELS, "chart-entropy"), np.uint8).reshape(360, 640, 4)
        rgb = chart[..., :3].astype(int)
        coloured = (rgb.max(axis=-1) - rgb.min(axis=-1) > 60) & (chart[..., 3] > 0)
        assert coloured.sum() > 500  # the UAVs' lines (over the team's black one) are drawn
        page.screenshot(path=str(artifacts / "view-finished-run.png"), full_page=True)
    finally:
        thread.stop()


def test_a_run_without_recorded_maps_still_shows_its_curves(page, tmp_path):
    out = tmp_path / "unrecorded"
    cfg = parse_mission({"mission": {"steps": 5}, "field": {"cells": 60}})
    run_sim(cfg, out, plots=False, record_beliefs=False)
    thread = ViewThread(ViewOptions(port=0))
    url = thread.start(out)
    try:
        page.goto(url)
        shown(page, 5)
        assert "no belief_steps.bin" in page.text_content("body")
        assert len(page.evaluate("series('entropy')")[0]["values"]) == 6
    finally:
        thread.stop()


def _start(*args: str, out: Path) -> tuple[subprocess.Popen[str], str]:
    """A ``uavsense`` command with --view on a free port; its process and page URL."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "missions.cli", *args, "--out", str(out), "--no-plots",
         "--view", "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=out.parent,
    )  # fmt: skip
    assert proc.stdout is not None
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        found = re.search(r"view: (http://\S+)", line)
        if found:
            return proc, found.group(1)
        if not line and proc.poll() is not None:
            break
    proc.kill()
    raise AssertionError(f"no view URL printed: {proc.stderr.read() if proc.stderr else ''}")


def _stop(proc: subprocess.Popen[str]) -> str:
    """Ctrl-C the lingering view; returns the rest of its output."""
    proc.send_signal(signal.SIGINT)
    rest, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    return rest


def test_a_live_sim_is_followed_and_survives_a_page_that_leaves(browser, page, tmp_path,
                                                               artifacts):  # fmt: skip
    out = tmp_path / "live"
    proc, url = _start("sim", QUICKSTART, "--set", "field.cells=120", "--set",
                       "mission.steps=80", "--pace", "12", out=out)  # fmt: skip
    try:
        page.goto(url)
        page.wait_for_function("window.uavsenseView.shown >= 0", timeout=15_000)
        first = int(page.text_content("#step"))
        before = canvas_rgb(page, "map-0", (120, 120))
        page.wait_for_function(f"window.uavsenseView.shown >= {first + 5}", timeout=15_000)
        assert int(page.text_content("#step")) >= first + 5  # the counter advances
        assert not np.array_equal(canvas_rgb(page, "map-0", (120, 120)), before)
        assert page.is_visible("#live")
        # The browser goes away mid-run, and a new page connects.
        page.close()
        again = browser.new_page(viewport={"width": 1400, "height": 1100})
        again.goto(url)
        again.wait_for_function("window.uavsenseView.socketOpen", timeout=15_000)
        now = again.evaluate("window.uavsenseView.stepsDone")
        assert now < 80, "the run ended before the page came back: pace it slower"
        again.wait_for_function("window.uavsenseView.complete", timeout=30_000)
        shown(again, 80)
        history = BeliefHistory(out / "belief_steps.bin")
        np.testing.assert_array_equal(
            canvas_rgb(again, "map-0", (120, 120)), palette.colour(history.beliefs_at(80)[0])
        )
        history.close()
        again.screenshot(path=str(artifacts / "view-live-sim.png"), full_page=True)
        again.close()
    finally:
        if proc.poll() is None:
            rest = _stop(proc)
            assert "run done; the view stays at" in rest


def test_a_live_flight_shows_each_vehicle(page, tmp_path, artifacts):
    out = tmp_path / "fly"
    proc, url = _start("fly", QUICKSTART, "--set", "field.cells=120", "--set",
                       "mission.steps=12", "--set", "team.uavs=2", "--set",
                       "team.start=random", out=out)  # fmt: skip
    try:
        page.goto(url)
        page.wait_for_selector("#vehicles-panel", state="visible", timeout=15_000)
        seen: list[list[dict]] = []
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and not page.evaluate("window.uavsenseView.complete"):
            vehicles = page.evaluate("window.uavsenseView.vehicles")
            if vehicles:
                seen.append(vehicles)
            time.sleep(0.2)
        assert page.evaluate("window.uavsenseView.complete")
        flying = [v for snap in seen for v in snap if v["armed"] and v["up_m"] is not None]
        assert {v["uav"] for v in flying} == {0, 1}
        assert all(v["link"] == "ok" for v in flying)
        assert all(v["battery_percent"] is not None for v in flying)
        assert max(v["up_m"] for v in flying) > 4.0  # in the air over the field
        modes = {v["mode"] for snap in seen for v in snap}
        assert len(modes - {"UNKNOWN"}) >= 2, modes  # e.g. take-off, then guided flight
        cells = page.locator("#vehicles tbody tr").first.locator("td").all_text_contents()
        assert cells[0] == "0" and cells[1] in modes
        shown(page, 12)
        page.screenshot(path=str(artifacts / "view-live-fly.png"), full_page=True)
    finally:
        if proc.poll() is None:
            _stop(proc)
        else:
            assert proc.returncode == 0, proc.stderr.read() if proc.stderr else ""
    assert os.path.exists(out / "summary.json")
