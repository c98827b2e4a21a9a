"""``uavsense sim``: one offline mission, its run folder written as it goes."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from autonomy.loop import StepDone
from lattice_sim.simulator import simulate
from missions.config import MissionConfig
from missions.progress import Progress
from missions.run_folder import RunFolder
from missions.signals import StopSignals

__all__ = ["run_sim"]


def run_sim(
    cfg: MissionConfig,
    out_dir: Path,
    *,
    overwrite: bool = False,
    plots: bool = True,
    progress: Progress | None = None,
    stop: StopSignals | None = None,
) -> dict[str, Any]:
    """Run one offline mission into ``out_dir``; returns the summary.

    Everything that can be wrong with the mission (a missing or unreadable image, a
    bad value) raises :class:`~missions.config.MissionError` before the folder is
    created. On KeyboardInterrupt the folder still gets its summary (``"interrupted":
    true``), final belief and plots of the steps done, and the interrupt propagates.
    A stop requested through ``stop`` (Ctrl-C, SIGTERM) ends the run the same way after
    the step in progress.
    """
    t_start = time.perf_counter()
    run = RunFolder.create(cfg, out_dir, overwrite=overwrite, tool="uavsense sim", plots=plots)
    world = run.world

    def on_step(done: StepDone) -> None:
        run.step(done)
        if progress is not None:
            progress(done.step, cfg.mission.steps)
        if stop is not None:
            stop.check()  # after the step's rows: a stop keeps every step done

    interrupted, loop_s = True, 0.0
    try:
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
