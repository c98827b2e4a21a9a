"""Benchmark: what ``sim --view`` costs a run, with a page following it.

For each mission, runs ``run_sim`` alternately without the view and with it, as
``sim --view`` does: the view's server in its process, and a client in a process of
its own doing what the page does (a WebSocket, and on every push the new steps and
the newest maps). Prints the median run time of both, of their decision loops (plan,
photo, update; no file output), the slowdowns, and how many map fetches the client
made. The run time leaves out the server's start (about 0.3 s, once: a Python
process importing aiohttp), which ``sim --view`` waits for before step 0.

    python bench/bench_view.py
    python bench/bench_view.py --repeat 5

Target (issue 14): ``sim --view`` at most ~10 % slower.
"""

from __future__ import annotations

import argparse
import asyncio
import multiprocessing
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import aiohttp

from missions.config import parse_mission
from missions.sim import run_sim
from missions.view.live import ViewProcess
from missions.view.options import ViewOptions

MISSIONS: dict[str, dict] = {
    "1 UAV, 300 steps, FoV 30°": {"mission": {"steps": 300}},
    "4 UAVs BM Bayes, 300 rounds": {
        "mission": {"steps": 300},
        "team": {"uavs": 4, "start": "random", "sharing": "bm", "comm_range_m": 25.0},
    },
}


async def _follow(url: str, stop: Any, fetches: Any) -> None:
    async with aiohttp.ClientSession() as s, s.ws_connect(url + "ws") as ws:
        known = 0
        while not stop.is_set():
            try:
                msg = await ws.receive_json(timeout=0.2)
            except TimeoutError:
                continue
            if msg.get("type") != "steps" or msg["steps_done"] < 0:
                continue
            async with s.get(f"{url}api/steps?from={known}") as r:
                known += len((await r.json())["steps"])
            async with s.get(f"{url}api/maps/{msg['steps_done']}") as r:
                await r.read()
            fetches.value += 1


def _page(url: str, stop: Any, fetches: Any) -> None:
    """Follows a live view as the page does (in a process of its own, as a browser
    is), until told to stop."""
    asyncio.run(_follow(url, stop, fetches))


class _Page:
    def __init__(self, url: str) -> None:
        ctx = multiprocessing.get_context("spawn")
        self.stop = ctx.Event()
        self._fetches = ctx.Value("i", 0)
        self._process = ctx.Process(target=_page, args=(url, self.stop, self._fetches))

    def start(self) -> None:
        self._process.start()

    def join(self, timeout_s: float) -> int:
        self._process.join(timeout_s)
        return int(self._fetches.value)


def run_once(mission: dict, view: bool) -> tuple[float, float, int]:
    cfg = parse_mission(mission)
    with tempfile.TemporaryDirectory() as tmp:
        thread = ViewProcess(ViewOptions(port=0)) if view else None
        pages: list[_Page] = []

        waited = [0.0]

        def started(run_dir: Path) -> None:
            assert thread is not None
            t = time.perf_counter()
            page = _Page(thread.start(run_dir))
            page.start()
            pages.append(page)
            time.sleep(1.0)  # the page's process starts and connects before the run
            waited[0] = time.perf_counter() - t

        t0 = time.perf_counter()
        summary = run_sim(cfg, Path(tmp) / "run", plots=False, started=started if view else None)
        wall = time.perf_counter() - t0
        fetches = 0
        for page in pages:
            page.stop.set()
            fetches = page.join(10)
        if thread is not None:
            thread.stop()
    # The server's start (~0.3 s, once) and the page's are not the run's.
    return wall - waited[0], summary["loop_s"], fetches


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(
        f"{'mission':32s} {'run s':>24s} {'decision loop s':>24s} {'fetches':>8s}\n"
        f"{'':32s} {'without   with  slower':>24s} {'without   with  slower':>24s}"
    )
    for name, mission in MISSIONS.items():
        without, with_, fetches = [], [], 0
        for _ in range(args.repeat):  # alternated: the machine's speed drifts
            without.append(run_once(mission, view=False))
            with_.append(run_once(mission, view=True))
            fetches = with_[-1][2]
        cells = []
        for i in (0, 1):
            a = statistics.median(r[i] for r in without)
            b = statistics.median(r[i] for r in with_)
            cells.append(f"{a:7.3f} {b:7.3f} {100 * (b / a - 1):6.1f}%")
        print(f"{name:32s} {cells[0]:>24s} {cells[1]:>24s} {fetches:8d}")


if __name__ == "__main__":
    main()
