"""Golden missions: fixed missions whose results are recorded and must not change.

Each case is a ``uavsense`` command line (``sim`` or ``fly``) on a shipped mission
file. Its *fingerprint* is what a refactor must keep: the per-step metrics and
trajectory exactly as written (repr floats), the summary's numbers, a SHA-256 of
every array in ``belief_final.npz``, and a strided sample of the final beliefs so
that a mismatch can say by how much. Flights on noiseless stubs record their
decisions (``flight.csv`` targets) the same way.

Regenerate every recording (only when a change of behaviour is intended, and say so
in the commit) with::

    python -m tests.golden.record
"""

from __future__ import annotations

import csv
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).resolve().parent / "data"
CONFIGS = ROOT / "missions" / "configs"
# One cell in SAMPLE_STRIDE along each axis is kept of each final belief map.
SAMPLE_STRIDE = 10
SUMMARY_KEYS = (
    "steps",
    "final",
    "final_exact",
    "mean_altitude_m",
    "start",
    "sweep_level",
    "terrain_vegetation_fraction",
)
FLIGHT_DECISION_COLUMNS = (
    "step",
    "uav",
    "target_north_m",
    "target_east_m",
    "target_altitude_m",
    "north_m",
    "east_m",
    "altitude_m",
)


@dataclass(frozen=True)
class Case:
    """One recorded mission: ``uavsense COMMAND CONFIG ARGS...``."""

    name: str
    command: str  # "sim" or "fly"
    config: str  # file in missions/configs
    args: tuple[str, ...] = ()

    def argv(self, out: Path) -> list[str]:
        return [
            self.command,
            str(CONFIGS / self.config),
            "--out",
            str(out),
            "--no-plots",
            *self.args,
        ]


def _sets(*pairs: str) -> tuple[str, ...]:
    return tuple(a for p in pairs for a in ("--set", p))


CASES: tuple[Case, ...] = (
    Case("sim-1uav-equal", "sim", "quickstart.toml", _sets("mission.steps=300")),
    Case("sim-1uav-biased", "sim", "quickstart.toml", _sets("mapping.weights=biased")),
    Case(
        "sim-1uav-adaptive-real",
        "sim",
        "fig4-real-weights.toml",
        _sets("mapping.weights=adaptive", "mapping.normalisation=tanh", "mission.steps=120"),
    ),
    Case(
        "sim-1uav-margin-3iter",
        "sim",
        "quickstart.toml",
        _sets("mapping.weights=biased", "mapping.region=margin", "mapping.iterations=3"),
    ),
    Case("sim-1uav-sweep", "sim", "quickstart.toml", _sets("planner.kind=sweep")),
    Case("sim-1uav-random", "sim", "quickstart.toml", _sets("planner.kind=random")),
    Case(
        "sim-1uav-evidence",
        "sim",
        "quickstart.toml",
        _sets("mapping.lbp=evidence", "mapping.weights=biased", "mapping.region=margin"),
    ),
    Case(
        "sim-1uav-evidence-map",
        "sim",
        "quickstart.toml",
        _sets(
            "mapping.lbp=evidence",
            "mapping.weights=biased",
            "mapping.region=map",
            "mission.steps=40",
        ),
    ),
    Case(
        "sim-1uav-none-tables",
        "sim",
        "quickstart.toml",
        _sets(
            "mapping.lbp=none",
            "sensor.false_positive_rates=[0.05, 0.1, 0.15, 0.2, 0.25, 0.3]",
            "sensor.false_negative_rates=[0.1, 0.15, 0.2, 0.25, 0.3, 0.35]",
        ),
    ),
    Case("sim-4uav-bm", "sim", "table2-real-team.toml", _sets("mission.steps=100")),
    Case(
        "sim-4uav-bs-igd-weighted",
        "sim",
        "table2-real-team.toml",
        _sets(
            "mission.steps=60",
            "team.sharing=bs",
            "planner.kind=igd",
            "team.fusion=weighted",
            "team.comm_metric=lattice-box",
        ),
    ),
    Case(
        "sim-3uav-evidence-bm-masked",
        "sim",
        "table2-real-team.toml",
        _sets(
            "mission.steps=60",
            "team.uavs=3",
            "mapping.lbp=evidence",
            "mapping.weights=biased",
            "mapping.region=margin",
            "team.masked=true",
            "team.fusion=confidence_weighted",
        ),
    ),
    Case(
        "sim-4uav-reference-biased-bs-ci",
        "sim",
        "table2-real-team.toml",
        _sets(
            "mission.steps=60",
            "mapping.weights=biased",
            "team.sharing=bs",
            "team.fusion=covariance_intersection",
        ),
    ),
    Case(
        "fly-mavsdk-px4",
        "fly",
        "quickstart.toml",
        ("--backend", "mavsdk", *_sets("mission.steps=12")),
    ),
    Case(
        "fly-pymavlink-ardupilot",
        "fly",
        "quickstart.toml",
        (
            "--backend",
            "pymavlink",
            *_sets("mission.steps=12", "vehicle.stub_flavour=ardupilot", "mapping.weights=biased"),
        ),
    ),
    Case(
        "fly-pymavlink-px4-2uav-bm",
        "fly",
        "quickstart.toml",
        ("--backend", "pymavlink", *_sets("mission.steps=6", "team.uavs=2", "team.sharing=bm")),
    ),
    Case(
        "fly-mavsdk-ardupilot-2uav-bs",
        "fly",
        "quickstart.toml",
        (
            "--backend",
            "mavsdk",
            *_sets(
                "mission.steps=6",
                "team.uavs=2",
                "team.sharing=bs",
                "vehicle.stub_flavour=ardupilot",
            ),
        ),
    ),
)


def _csv_rows(path: Path, columns: tuple[str, ...] | None = None) -> list[list[str]]:
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if columns is None:
        return rows
    index = [rows[0].index(c) for c in columns]
    return [[r[i] for i in index] for r in rows]


def _sha256(a: np.ndarray) -> str:
    a = np.ascontiguousarray(a)
    return hashlib.sha256(str(a.dtype).encode() + str(a.shape).encode() + a.tobytes()).hexdigest()


def fingerprint(out: Path, command: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """What a run folder must keep: ``(json-able record, arrays to store)``."""
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    npz = np.load(out / "belief_final.npz")
    record: dict[str, Any] = {
        "summary": {k: summary.get(k) for k in SUMMARY_KEYS},
        "metrics": _csv_rows(out / "metrics.csv"),
        "trajectory": _csv_rows(out / "trajectory.csv"),
        "sha256": {name: _sha256(npz[name]) for name in sorted(npz.files)},
    }
    if command == "fly":
        record["flight"] = _csv_rows(out / "flight.csv", FLIGHT_DECISION_COLUMNS)
        record["flight_aborted"] = summary["flight"]["aborted"]
    sample = {"belief_sample": npz["belief"][:, ::SAMPLE_STRIDE, ::SAMPLE_STRIDE].copy()}
    return record, sample


def paths(case: Case) -> tuple[Path, Path]:
    return DATA / f"{case.name}.json", DATA / f"{case.name}.npz"
