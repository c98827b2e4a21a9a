"""Benchmark: what ``sim --view`` costs a run, with a page following it.

For each mission, runs ``run_sim`` alternately without the view and with it: the
view's server in its thread, and a client doing what the page does (a WebSocket, and
on every push the new steps and the newest maps). Prints the median run time of
both and the slowdown, and how many map fetches the client made.

    python bench/bench_view.py
    python bench/bench_view.py --repeat 5

Target (issue 14): ``sim --view`` at most ~10 % slower.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import tempfile
import threading
import time
from pathlib import Path

import aiohttp

from missions.config import parse_mission
from missions.sim import run_sim
from missions.view.live import ViewThread
from missions.view.options import ViewOptions

MISSIONS: dict[str, dict] = {
    "1 UAV, 300 steps, FoV 30°": {"mission": {"steps": 300}},
    "4 UAVs BM Bayes, 300 rounds": {
        "mission": {"steps": 300},
        "team": {"uavs": 4, "start": "random", "sharing": "bm", "comm_range_m": 25.0},
    },
}


class _Page(threading.Thread):
    """Follows a live view as the page does, until told to stop."""

    def __init__(self, url: str) -> None:
        super().__init__(daemon=True)
        self.url = url
        self.fetches = 0
        self.stop = threading.Event()

    def run(self) -> None:
        asyncio.run(self._follow())

    async def _follow(self) -> None:
        async with aiohttp.ClientSession() as s, s.ws_connect(self.url + "ws") as ws:
            known = 0
            while not self.stop.is_set():
                try:
                    msg = await ws.receive_json(timeout=0.2)
                except TimeoutError:
                    continue
                if msg.get("type") != "steps" or msg["steps_done"] < 0:
                    continue
                async with s.get(f"{self.url}api/steps?from={known}") as r:
                    known += len((await r.json())["steps"])
                async with s.get(f"{self.url}api/maps/{msg['steps_done']}") as r:
                    await r.read()
                self.fetches += 1


def run_once(mission: dict, view: bool) -> tuple[float, int]:
    cfg = parse_mission(mission)
    with tempfile.TemporaryDirectory() as tmp:
        thread = ViewThread(ViewOptions(port=0)) if view else None
        pages: list[_Page] = []

        def started(run_dir: Path) -> None:
            assert thread is not None
            page = _Page(thread.start(run_dir))
            page.start()
            pages.append(page)
            time.sleep(0.3)  # the page connects before the run starts

        t0 = time.perf_counter()
        run_sim(cfg, Path(tmp) / "run", plots=False, started=started if view else None)
        wall = time.perf_counter() - t0
        fetches = 0
        for page in pages:
            page.stop.set()
            page.join(5)
            fetches = page.fetches
        if thread is not None:
            thread.stop()
    return wall - (0.3 if view else 0.0), fetches


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"{'mission':32s} {'without s':>10s} {'with s':>8s} {'slower':>7s} {'fetches':>8s}")
    for name, mission in MISSIONS.items():
        without, with_, fetches = [], [], 0
        for _ in range(args.repeat):  # alternated: the machine's speed drifts
            without.append(run_once(mission, view=False)[0])
            wall, fetches = run_once(mission, view=True)
            with_.append(wall)
        a, b = statistics.median(without), statistics.median(with_)
        print(f"{name:32s} {a:10.3f} {b:8.3f} {100 * (b / a - 1):6.1f}% {fetches:8d}")


if __name__ == "__main__":
    main()
