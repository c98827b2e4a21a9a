"""Turn a validated :class:`~missions.config.MissionConfig` into the objects that run it.

All randomness flows from ``mission.seed`` through one :class:`numpy.random.SeedSequence`
with a fixed spawn layout: terrain, team order, start poses, then one stream per UAV
for its planner and one per UAV for its camera noise.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autonomy.comm import CommGraph
from autonomy.fusion import FusionParams
from autonomy.lattice import Field, Lattice, Pose
from autonomy.mapping import make_mapper
from autonomy.planners import (
    IGdPlanner,
    IGPlanner,
    Planner,
    RandomPlanner,
    SweepPlanner,
    best_sweep_level,
)
from autonomy.scratch import Scratch
from autonomy.sensor import SensorModel
from autonomy.team import Agent, Rounds, Sharing, Team
from lattice_sim.camera import VirtualCamera
from lattice_sim.terrain import (
    ImageTerrainOptions,
    load_mask,
    read_image,
    synthetic_terrain,
    terrain_from_image,
)
from missions.config import MissionConfig, MissionError

__all__ = ["Streams", "World", "build_terrain", "build_world", "start_poses"]


@dataclass(frozen=True)
class Streams:
    terrain: np.random.Generator
    order: np.random.Generator
    starts: np.random.Generator
    planners: tuple[np.random.Generator, ...]
    cameras: tuple[np.random.Generator, ...]

    @classmethod
    def from_seed(cls, seed: int, uavs: int) -> Streams:
        terrain, order, starts, planners, cameras = np.random.SeedSequence(seed).spawn(5)
        return cls(
            np.random.default_rng(terrain),
            np.random.default_rng(order),
            np.random.default_rng(starts),
            tuple(np.random.default_rng(s) for s in planners.spawn(uavs)),
            tuple(np.random.default_rng(s) for s in cameras.spawn(uavs)),
        )


@dataclass(frozen=True, eq=False)
class World:
    """Everything a simulated mission needs."""

    config: MissionConfig
    terrain: np.ndarray
    team: Team
    camera: VirtualCamera
    streams: Streams
    sweep_level: int

    @property
    def lattice(self) -> Lattice:
        return self.config.lattice

    @property
    def field(self) -> Field:
        return self.config.lattice.field

    @property
    def sensor(self) -> SensorModel:
        return self.config.sensor


@functools.lru_cache(maxsize=4)
def _image_terrain(
    path: str, mtime_ns: int, size: int, cells: int, options: ImageTerrainOptions
) -> np.ndarray:
    """The terrain of an image, kept for the next run of this process: an experiment's
    worker runs hundreds of missions on one image, and reading and resampling it took
    13 ms a run. Keyed by the file's modification time and size too, so an image
    changed on disk is read again; ``options.gsd_m`` None takes the file's own."""
    del mtime_ns, size  # part of the key only
    rgb, gsd = read_image(path)
    if options.gsd_m is None:
        options = dataclasses.replace(options, gsd_m=gsd)
    terrain = terrain_from_image(rgb, cells, options)
    terrain.flags.writeable = False  # callers get copies
    return terrain


def build_terrain(cfg: MissionConfig, rng: np.random.Generator) -> np.ndarray:
    """Ground truth of the mission's field, ``(cells, cells)`` uint8."""
    f = cfg.field
    if f.terrain == "synthetic":
        return synthetic_terrain(f.cells, f.cluster_radius, rng=rng)
    try:
        if f.terrain == "mask":
            mask = load_mask(f.image)
            if mask.shape != (f.cells, f.cells):
                raise MissionError(
                    f"field.image = {f.image!r}: mask is {mask.shape[0]}x{mask.shape[1]}, "
                    f"field.cells is {f.cells} (resize the mask or set field.cells)"
                )
            return mask
        image = Path(f.image)
        stat = image.stat()
        terrain = _image_terrain(
            str(image.resolve()),
            stat.st_mtime_ns,
            stat.st_size,
            f.cells,
            ImageTerrainOptions(
                field_size_m=f.size_m,
                gsd_m=f.image_gsd_m,
                background_threshold=f.background_threshold,
                exg_threshold=f.exg_threshold,
                smoothing_sigma_cells=f.smoothing_sigma_cells,
            ),
        )
        return terrain.copy()
    except (OSError, ValueError) as exc:
        if isinstance(exc, MissionError):
            raise
        raise MissionError(f"field.image = {f.image!r}: {exc}") from None


def start_poses(cfg: MissionConfig, lattice: Lattice, rng: np.random.Generator) -> list[Pose]:
    """Start poses: the south-west corner at ``team.start_level`` for a lone UAV
    (``start = "auto"`` or ``"corner"``), distinct random lattice poses otherwise."""
    t = cfg.team
    mode = t.start if t.start != "auto" else ("corner" if t.uavs == 1 else "random")
    if mode == "corner":
        if t.uavs > 1:
            raise MissionError(
                f"team.start = 'corner': {t.uavs} UAVs cannot share one start pose "
                "(use 'random' or 'auto')"
            )
        return [Pose(0, 0, t.start_level)]
    h, n_levels = lattice.horizontal, lattice.levels
    flat = rng.choice(h * h * n_levels, size=t.uavs, replace=False)
    return [Pose(int(i // (h * n_levels)), int(i // n_levels % h), int(i % n_levels)) for i in flat]


def _planner(
    cfg: MissionConfig, lattice: Lattice, sensor: SensorModel, sweep: int, scratch: Scratch
) -> Planner:
    kind = cfg.planner.kind
    if kind == "ig":
        return IGPlanner(lattice, sensor, scratch=scratch)
    if kind == "igd":
        return IGdPlanner(lattice, sensor, scratch=scratch)
    if kind == "random":
        return RandomPlanner(lattice)
    return SweepPlanner(lattice, sweep)


def build_world(cfg: MissionConfig) -> World:
    """Build terrain, sensor, lattice, camera and team; raises MissionError on bad input."""
    lattice, sensor = cfg.lattice, cfg.sensor
    fld = lattice.field
    streams = Streams.from_seed(cfg.mission.seed, cfg.team.uavs)
    terrain = build_terrain(cfg, streams.terrain)
    sweep = (
        cfg.planner.sweep_level
        if cfg.planner.sweep_level is not None
        else best_sweep_level(lattice, sensor)
    )
    scratch = Scratch()  # the UAVs run one at a time: one set of work arrays
    truth = terrain.astype(np.float64)  # for the MSE: one copy, not one per UAV
    agents = [
        Agent(
            i,
            pose,
            make_mapper(fld.cells, sensor, cfg.mapping),
            _planner(cfg, lattice, sensor, sweep, scratch),
            streams.planners[i],
            truth=truth,
            scratch=scratch,
        )
        for i, pose in enumerate(start_poses(cfg, lattice, streams.starts))
    ]
    t = cfg.team
    comm = CommGraph(lattice, t.comm_metric, t.comm_range_m, t.comm_range_steps)
    sharing = Sharing(
        t.sharing,
        t.fusion,
        t.masked,
        FusionParams(t.fusion_alpha, t.fusion_consensus_eps, t.fusion_omega, t.fusion_clip),
    )
    return World(
        cfg,
        terrain,
        Team(agents, streams.order, comm=comm, sharing=sharing, rounds=Rounds(t.schedule)),
        VirtualCamera(terrain, fld, sensor),
        streams,
        sweep,
    )
