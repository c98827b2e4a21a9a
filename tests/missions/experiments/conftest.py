"""Fixtures of the experiment tests: a tiny experiment file of 2 conditions × 2 seeds."""

from pathlib import Path

import pytest

QUICK = Path(__file__).parents[3] / "missions" / "configs" / "quickstart.toml"


@pytest.fixture
def tiny_experiment(tmp_path):
    """``tiny_experiment(steps=10, seeds=2)``: the path of an experiment file of two
    planners on a 60-cell field."""

    def write(steps: int = 10, seeds: int = 2, extra: str = "") -> Path:
        path = tmp_path / "tiny.toml"
        path.write_text(
            f"""
[experiment]
title = "tiny"
seeds = {seeds}
metrics = ["entropy", "mse", "coverage"]

[[grid]]
name = "small"
mission = "{QUICK.as_posix()}"
set = {{ "field.cells" = 60, "mission.steps" = {steps} }}
vary = {{ "planner.kind" = ["ig", "random"] }}

[[paper]]
condition = "small/kind-ig"
mse = 0.2
{extra}
""",
            encoding="utf-8",
        )
        return path

    return write
