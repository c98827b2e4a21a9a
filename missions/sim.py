"""``uavsense sim``: one offline mission, its run folder written as it goes."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from autonomy.loop import StepDone
from lattice_sim.simulator import simulate
from missions.config import MissionConfig
from missions.progress import Progress
from missions.run_folder import RunFolder
from missions.signals import StopSignals

__all__ = ["run_sim"]


class _Pace:
    """Holds a run to a number of steps a second (None: as fast as it goes)."""

    def __init__(self, steps_per_s: float | None) -> None:
        self.period_s = 0.0 if steps_per_s is None else 1.0 / steps_per_s
        self.next_s = time.monotonic()

    def wait(self) -> None:
        if self.period_s:
            self.next_s = max(self.next_s + self.period_s, time.monotonic() - self.period_s)
            time.sleep(max(self.next_s - time.monotonic(), 0.0))


def run_sim(
    cfg: MissionConfig,
    out_dir: Path,
    *,
    overwrite: bool = False,
    plots: bool = True,
    progress: Progress | None = None,
    stop: StopSignals | None = None,
    started: Callable[[Path], None] | None = None,
    pace_steps_per_s: float | None = None,
    record_beliefs: bool = True,
) -> dict[str, Any]:
    """Run one offline mission into ``out_dir``; returns the summary.

    Everything that can be wrong with the mission (a missing or unreadable image, a
    bad value) raises :class:`~missions.config.MissionError` before the folder is
    created. On KeyboardInterrupt the folder still gets its summary (``"interrupted":
    true``), final belief and plots of the steps done, and the interrupt propagates.
    A stop requested through ``stop`` (Ctrl-C, SIGTERM) ends the run the same way after
    the step in progress (one during the last step leaves the run complete).
    ``started(out_dir)`` is called once the folder exists, before step 0 (the live
    view starts there); ``pace_steps_per_s`` slows the run down to that many steps a
    second, for a person watching it. ``record_beliefs``: write every step's maps to
    ``belief_steps.bin`` (an experiment's runs skip it).
    """
    t_start = time.perf_counter()
    run = RunFolder.create(
        cfg, out_dir, overwrite=overwrite, tool="uavsense sim", plots=plots, beliefs=record_beliefs
    )
    world = run.world
    pace = _Pace(pace_steps_per_s)

    def on_step(done: StepDone) -> None:
        run.step(done)
        pace.wait()
        if progress is not None:
            progress(done.step, cfg.mission.steps)
        # After the step's rows, so a stop keeps every step done; not after the last
        # one, where nothing is left to stop: that run is complete, not interrupted.
        if stop is not None and done.step < cfg.mission.steps:
            stop.check()

    interrupted, loop_s = True, 0.0
    try:
        if started is not None:
            started(out_dir)
        result = simulate(
            world.team,
            world.camera,
            world.lattice,
            cfg.mission.steps,
            camera_rngs=world.streams.cameras,
            on_step=on_step,
        )
        interrupted, loop_s = False, result.loop_s
    finally:
        summary = run.finish(
            loop_s=loop_s,
            wall_s=time.perf_counter() - t_start,
            interrupted=interrupted,
            plots=plots,
        )
    return summary
