"""``uavsense replay``: a planned replay run through the mission's decision loop.

The loop is the one ``sim`` and ``fly`` run (:class:`autonomy.loop.Mission`); each
photo request is answered by the virtual camera from the pose the log says the photo
was taken at, and the lattice pose the logged flight was at. The planner still
decides every step (its map is the one being rebuilt), and ``replay.json`` counts how
often it chose what the flight did: every time, for an unchanged ``fly`` run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from autonomy.loop import Mission
from autonomy.team import PhotoRequest
from missions.config import MissionError
from missions.progress import Progress
from missions.replay.plan import ReplayPlan
from missions.run_folder import RunFolder
from missions.signals import StopSignals

__all__ = ["run_replay"]


def _check_out(plan: ReplayPlan, out_dir: Path) -> None:
    source = Path(plan.info["source"]).resolve()
    if out_dir.resolve() == (source if source.is_dir() else source.parent):
        raise MissionError(
            f"--out {out_dir}: is where the replayed flight's files are; give another folder"
        )


def run_replay(
    plan: ReplayPlan,
    out_dir: Path,
    *,
    overwrite: bool = False,
    plots: bool = True,
    progress: Progress | None = None,
    stop: StopSignals | None = None,
    started: Callable[[Path], None] | None = None,
) -> dict[str, Any]:
    """Replay ``plan`` into the run folder ``out_dir``; ``started(out_dir)`` is called
    once the folder exists (the live view starts there).

    Returns
    -------
    dict
        The summary (``sim``'s, plus ``replay``: ``replay.json``'s content).
    """
    _check_out(plan, out_dir)
    t_start = time.perf_counter()
    run = RunFolder.create(
        plan.config, out_dir, overwrite=overwrite, tool="uavsense replay", plots=plots
    )
    world = run.world
    info = {**plan.info, "complete": False, "decisions": {"as_flown": 0, "total": 0}}
    run.write_json("replay.json", info)
    mission = Mission(world.team, plan.config.mission.steps)
    t_loop = time.perf_counter()
    try:
        if started is not None:
            started(out_dir)
        for item in mission:
            if not isinstance(item, PhotoRequest):
                run.step(item)
                if progress is not None:
                    progress(item.step, mission.steps)
                if stop is not None and item.step < mission.steps:
                    stop.check()  # not after the last step: that replay is complete
                continue
            found = plan.photo(item, world.lattice)
            if found is None:
                info["missing"] = {"step": item.step, "uav": item.uav}
                break
            (north, east, up), at = found
            info["decisions"]["total"] += 1
            info["decisions"]["as_flown"] += int(at == item.pose)
            obs = world.camera.observe(north, east, up, rng=world.streams.cameras[item.uav])
            mission.answer(obs, reached=at)
        else:
            info["complete"] = True
    finally:
        run.write_json("replay.json", info)
        summary = run.finish(
            loop_s=time.perf_counter() - t_loop,
            wall_s=time.perf_counter() - t_start,
            interrupted=not info["complete"],
            plots=plots,
            extra={"replay": info},
        )
    return summary
