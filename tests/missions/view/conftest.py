"""Fixtures of the view tests: small recorded runs, and a real headless Chromium."""

from __future__ import annotations

import json
import os
import struct
from pathlib import Path

import numpy as np
import pytest

from lattice_sim.simulator import simulate
from missions import belief_steps
from missions.belief_steps import quantise
from missions.config import parse_mission
from missions.run_folder import RunFolder

ROOT = Path(__file__).resolve().parents[3]
# Debian's package (apt install chromium), or another Chromium named by UAVSENSE_CHROMIUM.
CHROMIUM = Path(os.environ.get("UAVSENSE_CHROMIUM", "/usr/bin/chromium"))
# What the machine's closed network needs: no background connections, no sandbox as root.
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
SMALL_TEAM = {
    "mission": {"steps": 12, "seed": 4},
    "field": {"cells": 80},
    "team": {"uavs": 2, "start": "random", "sharing": "bm", "comm_range_m": 25.0},
}


def file_records(path: Path) -> tuple[dict, list[tuple[tuple[int, ...], bytes]]]:
    """A belief_steps.bin's JSON header, and every record's head fields and payload
    (as stored: compressed)."""
    data = path.read_bytes()
    at = len(belief_steps.MAGIC)
    (n,) = struct.unpack_from("<I", data, at)
    header = json.loads(data[at + 4 : at + 4 + n])
    pos, records = at + 4 + n, []
    while pos < len(data):
        fields = belief_steps.RECORD.unpack_from(data, pos)
        pos += belief_steps.RECORD.size
        records.append((fields, data[pos : pos + fields[-1]]))
        pos += fields[-1]
    return header, records


def record_run(out: Path, mission: dict) -> tuple[list[np.ndarray], list[list[tuple]]]:
    """Run ``mission`` into the run folder ``out`` as ``uavsense sim`` does; returns
    every step's quantised maps (uavs, rows, cols) and each UAV's footprint box."""
    run = RunFolder.create(parse_mission(mission), out, overwrite=False, tool="test")
    world = run.world
    maps: list[np.ndarray] = []
    footprints: list[list[tuple]] = []

    def on_step(done):
        run.step(done)
        maps.append(quantise(np.stack([a.mapper.belief for a in world.team.agents])))
        footprints.append(
            [
                (o.rows.start, o.rows.stop, o.cols.start, o.cols.stop)
                for o in (a.last_observation for a in world.team.agents)
            ]
        )

    result = simulate(
        world.team,
        world.camera,
        world.lattice,
        world.config.mission.steps,
        camera_rngs=world.streams.cameras,
        on_step=on_step,
    )
    run.finish(loop_s=result.loop_s, wall_s=result.loop_s, interrupted=False, plots=False)
    return maps, footprints


@pytest.fixture(scope="session")
def team_run(tmp_path_factory):
    """A finished 2-UAV run folder, with each step's maps and footprints as run."""
    out = tmp_path_factory.mktemp("view") / "team"
    maps, footprints = record_run(out, SMALL_TEAM)
    return out, maps, footprints


@pytest.fixture(scope="session")
def artifacts() -> Path:
    """Where browser tests keep their screenshots (UAVSENSE_TEST_ARTIFACTS, or
    test-artifacts/ in the repository)."""
    path = Path(os.environ.get("UAVSENSE_TEST_ARTIFACTS", ROOT / "test-artifacts"))
    path.mkdir(parents=True, exist_ok=True)
    return path


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium, the system's, driven by Playwright (a fresh profile).

    Per module: Playwright's synchronous API keeps an event loop running in this
    thread while it is open, and other tests call ``asyncio.run``."""
    from playwright.sync_api import sync_playwright

    assert CHROMIUM.exists(), (
        f"the browser tests need Chromium at {CHROMIUM}: apt install chromium, or set "
        "UAVSENSE_CHROMIUM to a Chromium or Chrome executable"
    )
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()
