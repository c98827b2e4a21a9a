"""The recorded golden missions give the same numbers and decisions, bit for bit.

A mismatch names what moved and by how much (largest relative change of a metric,
largest change of a belief cell in the recorded sample). Regenerate the recordings
with ``python -m tests.golden.record`` only for an intended change of behaviour.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from missions.cli import main as uavsense
from tests.golden.cases import CASES, Case, fingerprint, paths


def _largest_change(old: list[list[str]], new: list[list[str]]) -> str:
    worst, where = 0.0, ""
    for r, (a, b) in enumerate(zip(old, new, strict=False)):
        for c, (x, y) in enumerate(zip(a, b, strict=False)):
            if x == y:
                continue
            try:
                fx, fy = float(x), float(y)
            except ValueError:
                return f"row {r} column {c}: {x!r} became {y!r}"
            rel = abs(fx - fy) / max(abs(fx), 1e-300)
            if rel > worst or math.isnan(rel):
                worst, where = rel, f"row {r} column {old[0][c]}: {x} became {y}"
    return f"largest relative change {worst:.3g} at {where}"


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_golden_mission_is_unchanged(case: Case, tmp_path):
    json_path, npz_path = paths(case)
    expected = json.loads(json_path.read_text(encoding="utf-8"))
    out = tmp_path / "run"
    assert uavsense(case.argv(out)) == 0
    got, arrays = fingerprint(out, case.command)
    # Through JSON, as recorded (tuples become lists, floats round-trip exactly).
    got = json.loads(json.dumps(got))
    sample = np.load(npz_path)["belief_sample"]
    moved = float(np.max(np.abs(arrays["belief_sample"] - sample)))
    for key in ("metrics", "trajectory", "flight"):
        if key in expected:
            assert got[key] == expected[key], f"{key}.csv: " + _largest_change(
                expected[key], got[key]
            )
    assert got["summary"] == expected["summary"]
    assert got["sha256"] == expected["sha256"], (
        f"belief_final.npz changed; the recorded sample moved by up to {moved:.3g}"
    )
    assert got.get("flight_aborted") == expected.get("flight_aborted")
