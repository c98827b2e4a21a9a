"""Fixtures of the export tests: small run folders of sim (one UAV, a team, other
corners of the globe) and of fly, each made once per session."""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from missions.cli import main
from missions.config import load_mission
from missions.sim import run_sim

ROOT = Path(__file__).resolve().parents[3]
QUICKSTART = ROOT / "missions" / "configs" / "quickstart.toml"
# A sweep of 8 steps: three climbs over the SW corner, then five steps east.
SWEEP = ("planner.kind=sweep", "mission.steps=8")

_RUNS: dict[tuple[str, ...], Path] = {}


@pytest.fixture(scope="session")
def sim_run(tmp_path_factory) -> Callable[..., Path]:
    """``sim_run(*overrides)``: the run folder of quickstart with these ``--set``
    overrides after a sweep of 8 steps (made once per session: copy it to change it)."""

    def make(*overrides: str) -> Path:
        key = (*SWEEP, *overrides)
        if key not in _RUNS:
            out = tmp_path_factory.mktemp("sim") / "run"
            run_sim(load_mission(QUICKSTART, key), out, plots=False)
            _RUNS[key] = out
        return _RUNS[key]

    return make


@pytest.fixture(scope="session")
def fly_run(tmp_path_factory) -> Path:
    """The run folder of a two-step ``fly`` on a stub (pymavlink)."""
    out = tmp_path_factory.mktemp("fly") / "run"
    args = ["fly", str(QUICKSTART), "--out", str(out), "--no-plots", "--backend", "pymavlink"]
    assert main([*args, "--set", "mission.steps=2", "--set", "field.cells=80"]) == 0
    return out


@pytest.fixture
def copy_of(tmp_path) -> Callable[[Path], Path]:
    """``copy_of(run)``: a copy of a run folder, to damage."""

    def copy(run: Path) -> Path:
        return Path(shutil.copytree(run, tmp_path / "copy"))

    return copy


# ---- an independent UTM: Krüger's series (Karney 2011, to n^4: nanometres in a zone) ----


def utm_reference(lat_deg: float, lon_deg: float, zone: int) -> tuple[float, float]:
    """``(easting_m, northing_m)`` of a point in UTM zone ``zone`` (north or south by
    the sign of the latitude), written from the formulas, not through PROJ."""
    a, f, k0 = 6378137.0, 1 / 298.257223563, 0.9996
    n = f / (2 - f)
    big_a = a / (1 + n) * (1 + n**2 / 4 + n**4 / 64)
    alpha = (
        n / 2 - 2 * n**2 / 3 + 5 * n**3 / 16 + 41 * n**4 / 180,
        13 * n**2 / 48 - 3 * n**3 / 5 + 557 * n**4 / 1440,
        61 * n**3 / 240 - 103 * n**4 / 140,
        49561 * n**4 / 161280,
    )
    e = math.sqrt(f * (2 - f))
    phi = math.radians(lat_deg)
    lam = math.radians(lon_deg - (zone * 6 - 183))
    t = math.sinh(math.atanh(math.sin(phi)) - e * math.atanh(e * math.sin(phi)))
    xi0 = math.atan2(t, math.cos(lam))
    eta0 = math.atanh(math.sin(lam) / math.sqrt(1 + t * t))
    xi = xi0 + sum(al * math.sin(2 * j * xi0) * math.cosh(2 * j * eta0)
                   for j, al in enumerate(alpha, start=1))  # fmt: skip
    eta = eta0 + sum(al * math.cos(2 * j * xi0) * math.sinh(2 * j * eta0)
                     for j, al in enumerate(alpha, start=1))  # fmt: skip
    false_northing = 0.0 if lat_deg >= 0 else 10_000_000.0
    return 500_000.0 + k0 * big_a * eta, false_northing + k0 * big_a * xi


@pytest.fixture(scope="session")
def utm() -> Callable[[float, float, int], tuple[float, float]]:
    """``utm(lat_deg, lon_deg, zone)``: the UTM coordinates of a point, from Krüger's
    series (independent of PROJ and of the code under test)."""
    return utm_reference
