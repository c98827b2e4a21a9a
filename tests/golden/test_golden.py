"""The recorded golden missions give the same decisions and beliefs, bit for bit, and
the same metrics within 1e-6 relative.

Decisions, trajectories, coverage and the final beliefs (their SHA-256) must not move
at all. The entropy, MSE and misalignment columns, and the summary's running totals,
are allowed ``METRIC_RTOL``: the running metrics keep per-cell entropies in float32
(issue 16), which moves their last digits (by under 1e-7 relative on the recorded
missions), and the team's misalignment is summed per tile of the map (issue 13), which
moves them by under 1e-15; the totals recomputed in float64 from the final map
(``final_exact``) must still match exactly. A mismatch names what moved and by how
much (largest relative change of a value, largest change of a belief cell in the
recorded sample). Regenerate the recordings with ``python -m tests.golden.record``
only for an intended change of behaviour.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from missions.cli import main as uavsense
from tests.golden.cases import CASES, Case, fingerprint, paths

METRIC_RTOL = 1e-6
# Columns of metrics.csv (and keys of the summary's "final") summed in an order that
# a change of precision or of summation moved.
RUNNING_METRICS = frozenset({"entropy", "mse", "misalignment"})


def _close(x: str, y: str) -> bool:
    try:
        fx, fy = float(x), float(y)
    except ValueError:
        return x == y
    return math.isclose(fx, fy, rel_tol=METRIC_RTOL, abs_tol=0.0)


def _same_rows(old: list[list[str]], new: list[list[str]]) -> bool:
    """Equal, except that running-metric columns may differ by ``METRIC_RTOL``."""
    if len(old) != len(new) or old[:1] != new[:1]:
        return False
    loose = {c for c, name in enumerate(old[0]) if name in RUNNING_METRICS}
    for a, b in zip(old[1:], new[1:], strict=True):
        if len(a) != len(b):
            return False
        for c, (x, y) in enumerate(zip(a, b, strict=True)):
            if x != y and not (c in loose and _close(x, y)):
                return False
    return True


def _same_summary(old: dict, new: dict) -> bool:
    """Equal, except the running totals of ``final``, within ``METRIC_RTOL``."""
    if set(old) != set(new):
        return False
    for key in old:
        if key != "final":
            if old[key] != new[key]:
                return False
            continue
        a, b = old[key], new[key]
        if set(a) != set(b):
            return False
        for name, x in a.items():
            y = b[name]
            if x != y and not (name in RUNNING_METRICS and math.isclose(x, y, rel_tol=METRIC_RTOL)):
                return False
    return True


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
            assert _same_rows(expected[key], got[key]), f"{key}.csv: " + _largest_change(
                expected[key], got[key]
            )
    assert _same_summary(expected["summary"], got["summary"]), (
        f"summary.json changed: {expected['summary']} became {got['summary']}"
    )
    assert got["sha256"] == expected["sha256"], (
        f"belief_final.npz changed; the recorded sample moved by up to {moved:.3g}"
    )
    assert got.get("flight_aborted") == expected.get("flight_aborted")
