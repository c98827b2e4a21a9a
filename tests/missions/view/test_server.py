"""The view's server over real HTTP and WebSocket (aiohttp's client): what it serves of
a run folder, live updates, disconnecting pages, and the addresses it refuses."""

from __future__ import annotations

import asyncio
import csv
import threading

import aiohttp
import numpy as np
import pytest
import yarl

from missions.belief_steps import BeliefHistory
from missions.config import MissionError, parse_mission
from missions.sim import run_sim
from missions.view import palette
from missions.view.live import ViewThread
from missions.view.options import ViewOptions, check_host
from missions.view.server import ViewServer

FREE = ViewOptions(port=0)


@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.20", "::", "example.org"])
def test_non_loopback_hosts_are_refused_unless_asked(host):
    with pytest.raises(MissionError, match=f"--host {host}: not a loopback.*--allow-remote"):
        check_host(host, allow_remote=False)
    check_host(host, allow_remote=True)


@pytest.mark.parametrize("host", ["127.0.0.1", "127.0.0.2", "::1", "localhost"])
def test_loopback_hosts_are_served(host):
    check_host(host, allow_remote=False)


def test_the_server_itself_refuses_a_public_bind(team_run):
    with pytest.raises(MissionError, match="not a loopback"):
        ViewServer(team_run[0], host="0.0.0.0")


def test_a_folder_that_is_no_run_is_reported(tmp_path):
    with pytest.raises(MissionError, match="not a run folder"):
        ViewServer(tmp_path)


async def _get(session, url, kind="json"):
    async with session.get(url) as r:
        r.raise_for_status()
        return await (r.json() if kind == "json" else r.read())


def test_a_finished_run_is_served_whole(team_run):
    out, maps, _ = team_run

    async def main():
        server = ViewServer(out)
        url = await server.start()
        try:
            async with aiohttp.ClientSession() as s:
                meta = await _get(s, url + "api/meta")
                steps = await _get(s, url + "api/steps?from=0")
                later = await _get(s, url + "api/steps?from=10")
                raw = await _get(s, url + "api/maps/6", "bytes")
                page = await _get(s, url, "bytes")
                js = await _get(s, url + "static/view.js", "bytes")
                async with s.get(url + "api/maps/13") as r:
                    missing = r.status
                # Sent as is (a client would resolve a plain ".."): the server sees it.
                sneaky = yarl.URL(url + "static/..%2Fserver.py", encoded=True)
                async with s.get(sneaky) as r:
                    escape = r.status
        finally:
            await server.stop()
        return meta, steps, later, raw, page, js, missing, escape

    meta, steps, later, raw, page, js, missing, escape = asyncio.run(main())
    assert (meta["uavs"], meta["rows"], meta["cols"], meta["steps_done"]) == (2, 80, 80, 12)
    assert meta["complete"] and meta["lut"] == palette.lut().tolist()
    with open(out / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    entropy = [[float(r["entropy"]) for r in rows if r["uav"] == str(i)] for i in (0, 1)]
    assert [[u["entropy"] for u in s["uavs"]] for s in steps["steps"]] == [
        list(e) for e in zip(*entropy, strict=True)
    ]
    team = [float(r["misalignment"]) for r in rows if r["uav"] == "-1"]
    assert [s["team"]["misalignment"] for s in steps["steps"]] == team
    assert [s["step"] for s in later["steps"]] == [10, 11, 12]
    history = BeliefHistory(out / "belief_steps.bin")
    cells = np.frombuffer(raw, np.uint8).reshape(3, 80, 80)
    np.testing.assert_array_equal(cells[0], history.truth)
    np.testing.assert_array_equal(cells[1:], maps[6])
    history.close()
    assert b'<script src="/static/view.js">' in page and b"WebSocket" in js
    assert missing == 404 and escape == 404


def test_a_live_run_is_followed_and_a_page_may_leave_and_come_back(tmp_path):
    """A paced sim writes its folder in a thread; a WebSocket client hears the steps
    advance, drops the connection abruptly mid-run, reconnects, and hears the end."""
    out = tmp_path / "live"
    cfg = parse_mission({"mission": {"steps": 30, "seed": 2}, "field": {"cells": 80}})
    thread = ViewThread(FREE)
    urls: list[str] = []
    ready = threading.Event()

    def started(run_dir):
        urls.append(thread.start(run_dir))
        ready.set()

    sim = threading.Thread(
        target=run_sim,
        args=(cfg, out),
        kwargs={"plots": False, "started": started, "pace_steps_per_s": 40.0},
    )
    sim.start()
    assert ready.wait(30)
    url = urls[0]

    async def listen(session, until):
        heard = []
        async with session.ws_connect(url + "ws") as ws:
            async for msg in ws:
                data = msg.json()
                if data["type"] == "steps":
                    heard.append(data)
                    if until(data):
                        break
        return heard

    async def main():
        async with aiohttp.ClientSession() as s:
            first = await listen(s, lambda d: d["steps_done"] >= 8)
            # An abrupt exit: the socket closed under the server, no close frame.
            ws = await s.ws_connect(url + "ws")
            await ws.receive()
            ws._response.connection.transport.abort()
            await asyncio.sleep(0.3)
            second = await listen(s, lambda d: d["complete"])
            steps = await _get(s, url + "api/steps?from=0")
        return first, second, steps

    try:
        first, second, steps = asyncio.run(main())
    finally:
        sim.join(60)
        thread.stop()
    done = [d["steps_done"] for d in first + second]
    assert done == sorted(done) and len(set(done)) >= 4  # heard it advance, in order
    assert first[0]["steps_done"] < 8 <= first[-1]["steps_done"]
    assert second[-1] == {"type": "steps", "steps_done": 30, "complete": True}
    assert [s["step"] for s in steps["steps"]] == list(range(31))


def test_a_port_in_use_is_reported(team_run):
    async def main():
        first = ViewServer(team_run[0])
        url = await first.start()
        port = int(url.rsplit(":", 1)[1].strip("/"))
        try:
            with pytest.raises(MissionError, match=f"--port {port}: cannot listen"):
                await ViewServer(team_run[0], port=port).start()
        finally:
            await first.stop()

    asyncio.run(main())


def test_a_failing_vehicle_source_does_not_stop_the_updates(team_run):
    """A tick that fails (here a position that JSON cannot carry) is logged; the next
    ones go on, and the pages keep hearing of the vehicles."""
    calls = []

    def vehicles():
        calls.append(1)
        return [{"uav": 0, "north_m": float("nan") if len(calls) < 3 else 1.5}]

    async def main():
        server = ViewServer(team_run[0], vehicles=vehicles)
        url = await server.start()
        heard = []
        try:
            async with aiohttp.ClientSession() as s, s.ws_connect(url + "ws") as ws:
                async for msg in ws:
                    data = msg.json()
                    if data["type"] == "vehicles":
                        heard.append(data["vehicles"])
                        break
        finally:
            await server.stop()  # no error left behind for it either
        return heard

    async def bounded():
        return await asyncio.wait_for(main(), timeout=10)  # a dead pusher: never heard

    assert asyncio.run(bounded()) == [[{"uav": 0, "north_m": 1.5}]]


def test_other_hosts_and_other_sites_get_nothing(team_run):
    """DNS rebinding (a foreign Host) and a foreign page's WebSocket (Origin) are
    refused on loopback; our own page is served."""

    async def main():
        server = ViewServer(team_run[0])
        url = await server.start()
        port = url.rsplit(":", 1)[1].strip("/")
        try:
            async with aiohttp.ClientSession() as s:
                statuses = {}
                for name, headers in {
                    "own": {},
                    "localhost": {"Host": f"localhost:{port}"},
                    "rebound": {"Host": f"evil.example:{port}"},
                    "foreign page": {"Origin": "http://evil.example"},
                    "own page": {"Origin": f"http://127.0.0.1:{port}"},
                }.items():
                    async with s.get(url + "api/meta", headers=headers) as r:
                        statuses[name] = r.status
        finally:
            await server.stop()
        return statuses

    assert asyncio.run(main()) == {
        "own": 200,
        "localhost": 200,
        "rebound": 403,
        "foreign page": 403,
        "own page": 200,
    }
