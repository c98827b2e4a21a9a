"""Fixtures of the replay tests: fly runs to replay, and logs written on purpose."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from mavlink_bridge.dialect import mav
from mavlink_bridge.frames import Anchor
from mavlink_bridge.logs.tlog import TlogWriter
from missions.cli import main

FLY_MISSION = """
[mission]
name = "replay-test"
steps = {steps}
seed = 5

[team]
uavs = {uavs}
sharing = "{sharing}"

[vehicle]
backend = "{backend}"
speedup = 40
"""

_FLOWN: dict[tuple[str, int, str], Path] = {}


@pytest.fixture(scope="session")
def flown(tmp_path_factory) -> Callable[..., Path]:
    """``flown(backend, uavs, sharing, steps=4)``: the run folder of a ``fly`` on stubs
    (flown once per session and kept; copy it before changing it)."""

    def fly(backend: str, uavs: int = 1, sharing: str = "none", steps: int = 4) -> Path:
        key = (backend, uavs, sharing, steps)
        if key not in _FLOWN:
            root = tmp_path_factory.mktemp(f"fly-{backend}-{uavs}-{sharing}")
            cfg = root / "mission.toml"
            cfg.write_text(FLY_MISSION.format(steps=steps, uavs=uavs, sharing=sharing,
                                              backend=backend), encoding="utf-8")  # fmt: skip
            out = root / "run"
            assert main(["fly", str(cfg), "--out", str(out), "--no-plots"]) == 0
            _FLOWN[key] = out
        return _FLOWN[key]

    return fly


@pytest.fixture
def copy_of() -> Callable[[Path, Path], Path]:
    """``copy_of(folder, where)``: a copy of a run folder to change."""

    def copy(folder: Path, where: Path) -> Path:
        return Path(shutil.copytree(folder, where))

    return copy


def _hover_flight(path: Path, *, system: int = 1, home=(47.397742, 8.545594, 488.0)) -> Path:
    """A .tlog of a vehicle that climbs to 20 m, hovers at three places and lands."""
    m = mav.MAVLink(None, srcSystem=system, srcComponent=1)
    w = TlogWriter(path)
    t = 1_700_000_000.0
    armed = mav.MAV_MODE_FLAG_SAFETY_ARMED | mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    w.write(m.home_position_encode(int(home[0] * 1e7), int(home[1] * 1e7), int(home[2] * 1e3),
                                   0, 0, 0, [1, 0, 0, 0], 0, 0, 0).pack(m), t)  # fmt: skip
    k = 0
    for _ in range(10):  # 2 s on the ground, disarmed
        k += 1
        w.write(m.heartbeat_encode(2, 3, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 3).pack(m),
                t + k * 0.2)  # fmt: skip
        w.write(m.global_position_int_encode(k * 200, int(home[0] * 1e7), int(home[1] * 1e7),
                                             int(home[2] * 1e3), 0, 0, 0, 0, 0).pack(m),
                t + k * 0.2)  # fmt: skip
    # (north_m, east_m, up_m, seconds there)
    legs = [(10, 10, 20, 2.0), (30, 10, 20, 2.0), (30, 30, 20, 2.0)]
    for north, east, up, stay in legs:
        for phase, speed in (("move", 3.0), ("hover", 0.0)):
            for _ in range(int((stay if phase == "hover" else 1.0) * 5)):
                k += 1
                lat, lon, _ = Anchor(*home).to_geodetic(north, east, up)
                w.write(m.heartbeat_encode(2, 3, armed, 4, 4).pack(m), t + k * 0.2)
                w.write(m.global_position_int_encode(k * 200, int(lat * 1e7), int(lon * 1e7),
                                                     int((home[2] + up) * 1e3), int(up * 1e3),
                                                     int(speed * 100), 0, 0, 0).pack(m),
                        t + k * 0.2)  # fmt: skip
    w.close()
    return path


@pytest.fixture
def hover_flight() -> Callable[..., Path]:
    """``hover_flight(path, system=1, home=(lat, lon, alt))``: a .tlog with three hovers
    at (10, 10), (30, 10), (30, 30) m from home, 20 m up."""
    return _hover_flight
