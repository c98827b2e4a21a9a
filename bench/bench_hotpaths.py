"""Benchmark: each hot path's time beside the time its memory traffic needs.

Runs real missions (one core) with the hot paths timed in place, so every call sees
the state and cache a mission gives it, and prints per hot path: calls, cells per
call, time, ns per cell, the bytes it must touch (reads and writes of its inputs and
outputs, nothing for temporaries), the bandwidth that achieves, and how many times
the memory-bound time it is. The bandwidth is measured first, in this script: a copy
at the size of a map (it stays in cache) and one far larger than the caches (DRAM).

    python bench/bench_hotpaths.py              # pinned to one core
    python bench/bench_hotpaths.py --steps 100  # shorter missions

A hot path far above its memory-bound time is bound by arithmetic (logarithms,
divisions) or by per-call overhead on small boxes, not by memory traffic.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import autonomy.alignment
import autonomy.crf
import autonomy.evidence
import autonomy.kernels
import autonomy.planners
import autonomy.reference
import autonomy.running_metrics
import autonomy.team
from autonomy.boxes import area
from lattice_sim.simulator import simulate
from missions.build import build_world
from missions.config import load_mission, parse_mission

TEAM_MISSION = Path(__file__).parents[1] / "missions" / "configs" / "table2-real-team.toml"
F64, F32 = 8, 4


@dataclass
class Tally:
    """Time, calls, cells and bytes of one hot path over a mission."""

    calls: int = 0
    cells: int = 0
    bytes: int = 0
    seconds: float = 0.0


def bandwidth_gbs(nbytes: int, repeat: int) -> float:
    """Copy bandwidth (bytes read + written per second) for arrays of ``nbytes``."""
    src = np.random.default_rng(0).random(nbytes // 8)
    dst = np.empty_like(src)
    np.copyto(dst, src)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        np.copyto(dst, src)
        best = min(best, time.perf_counter() - t0)
    return 2 * src.nbytes / best / 1e9


@contextmanager
def timed(
    owner: Any, name: str, tally: Tally, cost: Callable[[tuple, dict, Any], tuple[int, int]]
) -> Iterator[None]:
    """Time ``owner.name`` while the block runs; ``cost(args, kwargs, result)`` gives
    the ``(cells, bytes)`` of one call."""
    original = getattr(owner, name)

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        result = original(*args, **kwargs)
        tally.seconds += time.perf_counter() - t0
        cells, nbytes = cost(args, kwargs, result)
        tally.calls += 1
        tally.cells += cells
        tally.bytes += nbytes
        return result

    setattr(owner, name, wrapper)
    try:
        yield
    finally:
        setattr(owner, name, original)


def _size(a: np.ndarray) -> int:
    return int(a.size)


# (label, owner, attribute, cost per call). Bytes are the minimum a path must move:
HOT_PATHS: tuple[tuple[str, Any, str, Callable[[tuple, dict, Any], tuple[int, int]]], ...] = (
    # IG: read the belief over each level's union of candidate footprints.
    (
        "IG over candidate footprints",
        autonomy.planners,
        "negative_gain",
        lambda a, k, r: (_size(a[0]), F64 * _size(a[0])),
    ),
    # The same in float64, when the float32 screen leaves the choice open.
    (
        "  float64 IG (screen undecided)",
        autonomy.planners,
        "information_gain",
        lambda a, k, r: (_size(r), F64 * _size(r)),
    ),
    # Bayes update: read belief and photo (uint8), write belief.
    (
        "Bayes update of the footprint",
        autonomy.reference.BayesMapper,
        "_update",
        lambda a, k, r: (_size(a[1].z), (2 * F64 + 1) * _size(a[1].z)),
    ),
    # Reference LBP, one sweep from uniform messages: read and write the region.
    (
        "reference LBP sweep",
        autonomy.reference,
        "refine_reference",
        lambda a, k, r: (_size(a[0]), 2 * F64 * _size(a[0])),
    ),
    # Evidence solve: counted per sweep below (4 message planes and the odds read,
    # 4 planes written, per cell per sweep).
    (
        "evidence solve (per solve)",
        autonomy.evidence,
        "solve_evidence",
        lambda a, k, r: (_size(a[0]), 0),
    ),
    # Its loop of sweeps over the box that still moves (cells × sweeps: 4 message
    # planes and the odds read, 4 planes written, a cell a sweep), compiled or in numpy:
    # whichever ran has calls.
    (
        "  its sweeps (C, cells × sweeps)",
        autonomy.kernels,
        "lbp_solve",
        lambda a, k, r: (r[3], 9 * F64 * r[3]),
    ),
    (
        "  its sweeps (numpy)",
        autonomy.crf,
        "_sweep",
        lambda a, k, r: (_size(a[0]), 9 * F64 * _size(a[0])),
    ),
    # Fusion: read local and news, write local, over the changed region.
    (
        "fusion of a news belief",
        autonomy.reference.BayesMapper,
        "fuse",
        lambda a, k, r: (area(r[0]), 3 * F64 * area(r[0])),
    ),
    # Metrics: read belief, truth, stored entropy (f32) and squared error; write both.
    (
        "metric refresh (entropy, MSE)",
        autonomy.running_metrics.RunningMetrics,
        "_refresh_box",
        lambda a, k, r: (
            area((a[1], a[2])),
            (4 * F64 + 2 * F32) * area((a[1], a[2])),
        ),
    ),
    # Misalignment: read both maps of a pair over the box summed again.
    (
        "misalignment, a pair's box",
        autonomy.alignment.Misalignment,
        "_resum",
        lambda a, k, r: (area(a[2]), 2 * F64 * area(a[2])),
    ),
    # News maps: per observation its photo and the box's log-odds read and written;
    # then the box's belief and carried mask written.
    (
        "news map",
        autonomy.team,
        "build_news",
        lambda a, k, r: (
            0 if r is None else _size(r.belief),
            0
            if r is None
            else sum((1 + 2 * F64) * _size(o.z) for o in a[0]) + (F64 + 1) * _size(r.belief),
        ),
    ),
)


def run_mission(make: Callable[[], Any], steps: int) -> tuple[float, dict[str, Tally]]:
    world = make()
    simulate(world.team, world.camera, world.lattice, 3, camera_rngs=world.streams.cameras)
    world = make()
    tallies = {name: Tally() for name, *_ in HOT_PATHS}
    team = world.team
    with _all_timed(tallies):
        # Each round's misalignment, as a run folder's metrics read it (outside the
        # loop's time, as there).
        res = simulate(
            team, world.camera, world.lattice, steps, camera_rngs=world.streams.cameras,
            on_step=lambda done: team.misalignment(),
        )  # fmt: skip
    return res.loop_s, tallies


@contextmanager
def _all_timed(tallies: dict[str, Tally]) -> Iterator[None]:
    with ExitStack() as stack:
        for name, owner, attr, cost in HOT_PATHS:
            stack.enter_context(timed(owner, attr, tallies[name], cost))
        yield


def single(steps: int, fov_deg: float, lbp: str) -> Callable[[], Any]:
    mapping = {"lbp": lbp, "weights": "biased"}
    if lbp == "evidence":
        mapping["region"] = "margin"
    cfg = parse_mission(
        {
            "mission": {"steps": steps, "seed": 0},
            "mapping": mapping,
            "planner": {"kind": "ig"},
            "sensor": {"fov_deg": fov_deg},
        }
    )
    return lambda: build_world(cfg)


def team(steps: int, uavs: int, fusion: str) -> Callable[[], Any]:
    cfg = load_mission(
        TEAM_MISSION,
        [
            f"team.uavs={uavs}",
            f"mission.steps={steps}",
            "mission.seed=0",
            "team.sharing=bm",
            f"team.fusion={fusion}",
            "planner.kind=ig",
        ],
    )
    return lambda: build_world(cfg)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--all-cores", action="store_true", help="do not pin to one core")
    args = p.parse_args()
    if not args.all_cores and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    cache_bw = bandwidth_gbs(400 * 400 * F64, 200)
    dram_bw = bandwidth_gbs(512 * 2**20, 5)
    print(
        f"copy bandwidth, one core: {cache_bw:.1f} GB/s at a map's size (1.3 MB, in cache), "
        f"{dram_bw:.1f} GB/s from DRAM (512 MiB); memory-bound times below use the "
        "in-cache figure (the maps stay in cache), ×bound is time / that"
    )
    built = autonomy.kernels.COMPILED_METRICS, autonomy.kernels.COMPILED_EXACT
    print(
        "compiled kernels: metric refresh {}, fusion, Bayes update, LBP, misalignment {}".format(
            *("yes" if b else "no" for b in built)
        )
    )
    missions = (
        ("1 UAV, reference, FoV 30°", single(args.steps, 30, "reference")),
        ("1 UAV, reference, FoV 60°", single(args.steps, 60, "reference")),
        ("1 UAV, evidence, FoV 30°", single(args.steps, 30, "evidence")),
        ("8 UAVs, BM, Bayes fusion", team(args.steps, 8, "bayes")),
        ("4 UAVs, BM, weighted fusion (whole map)", team(args.steps, 4, "weighted")),
    )
    head = (
        f"  {'hot path':32s} {'calls':>6s} {'cells/call':>10s} {'ms':>8s} {'ns/cell':>8s} "
        f"{'MB':>8s} {'GB/s':>6s} {'bound ms':>9s} {'×bound':>7s}"
    )
    for label, make in missions:
        loop_s, tallies = run_mission(make, args.steps)
        print(f"\n{label}, {args.steps} steps: decision loop {1e3 * loop_s:.1f} ms")
        print(head)
        for name, t in tallies.items():
            if not t.calls:
                continue
            ms = 1e3 * t.seconds
            line = (
                f"  {name:32s} {t.calls:6d} {t.cells / t.calls:10.0f} {ms:8.1f} "
                f"{1e9 * t.seconds / max(t.cells, 1):8.2f}"
            )
            if t.bytes:
                bound_ms = 1e3 * t.bytes / (cache_bw * 1e9)
                line += (
                    f" {t.bytes / 1e6:8.1f} {t.bytes / t.seconds / 1e9:6.1f} {bound_ms:9.2f} "
                    f"{ms / bound_ms:7.1f}"
                )
            print(line)


if __name__ == "__main__":
    main()
