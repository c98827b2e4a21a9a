"""REPORT.md: ours beside the paper, the disagreements and orderings, the figures."""

import numpy as np
import pytest

from missions.experiments import load_experiment, plan_runs, run_spec
from missions.experiments.report import compare, write_report
from missions.experiments.report.sections import fmt
from missions.experiments.report.sensing import sensing_curves

EXPLAINED = """
[[why]]
condition = "small/*"
metric = "mse"
text = "A ten-step mission is far from converged."

[[claim]]
text = "IG ends below Random in MSE"
metric = "mse"
order = ["small/kind-ig", "small/kind-random"]

[[claim]]
text = "Random ends below IG in coverage (false on purpose)"
metric = "coverage"
order = ["small/kind-ig", "small/kind-random"]
why_not = "The test says so."
"""


def _entry(label, **values):
    return {"condition": label, "runs": 2, **values}


def test_a_value_more_than_twice_the_papers_is_a_disagreement_with_its_reason(tiny_experiment):
    spec = load_experiment(tiny_experiment(extra=EXPLAINED))
    table = [_entry("small/kind-ig", mse=0.41, entropy=1.0, coverage=1.0)]
    (d,) = compare.disagreements(spec, table)
    assert (d.condition, d.metric, d.paper) == ("small/kind-ig", "mse", 0.2)
    assert d.ratio == pytest.approx(2.05)
    assert "×2" in d.sentence() and "far from converged" in d.sentence()
    assert compare.disagreements(spec, [_entry("small/kind-ig", mse=0.39)]) == []
    assert compare.disagreements(spec, [_entry("small/kind-ig", mse=0.099)])  # ×0.495
    assert compare.paper_value(spec, "small/kind-random", "mse") is None


def test_the_papers_orderings_are_checked_on_the_means():
    from missions.experiments.spec import Claim, ExperimentSpec

    claim = Claim("a ≤ b ≤ c", "mse", ("x/a*", "x/b", "x/c"), why_not="because")
    spec = ExperimentSpec("t", None, "t", 1, "table", claims=(claim,))
    table = [_entry("x/a1", mse=1.0), _entry("x/a2", mse=3.0), _entry("x/b", mse=2.5),
             _entry("x/c", mse=2.6)]  # fmt: skip
    (check,) = compare.check_claims(spec, table)
    assert check.means == (2.0, 2.5, 2.6) and check.holds
    table[3]["mse"] = 2.4
    (check,) = compare.check_claims(spec, table)
    assert not check.holds and "does NOT hold" in check.sentence() and "because" in check.sentence()


def test_the_report_shows_every_condition_beside_the_paper_and_embeds_its_figures(
    tiny_experiment, tmp_path
):
    spec = load_experiment(tiny_experiment(extra=EXPLAINED))
    out = tmp_path / "exp"
    rows = run_spec(spec, out, workers=2)
    text = (out / "REPORT.md").read_text()
    ig = [r["mse"] for r in rows[""] if r["condition"] == "small/kind-ig"]
    mean = sum(ig) / len(ig)
    assert f"{mean:.4g} ± " in text  # ours, with its spread
    assert f"| 0.2 | {mean / 0.2:.2f} |" in text  # the paper's value and the ratio
    assert "IG ends below Random in MSE" in text
    assert "(false on purpose)" in text and "does NOT hold. The test says so." in text
    images = [line[line.index("(") + 1 : -1] for line in text.splitlines() if line.startswith("![")]
    assert len(images) >= 2  # the curves and the 3-D trajectory
    for image in images:
        png = out / image
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "figures" / "tiny-small-curves.pdf").read_bytes()[:4] == b"%PDF"


def test_a_report_of_a_partial_experiment_says_what_is_missing(tiny_experiment, tmp_path):
    spec = load_experiment(tiny_experiment())
    out = tmp_path / "empty"
    out.mkdir()
    write_report(spec, out, plan_runs(spec))
    assert "No finished runs yet." in (out / "REPORT.md").read_text()


def test_the_sensing_curves_peak_where_the_sweep_level_is_chosen():
    from autonomy.lattice import Field, Lattice
    from autonomy.planners import best_sweep_level
    from autonomy.sensor import SensorModel

    curves = sensing_curves({"b": [0.015], "fov_deg": [30], "max_altitude_m": 40.0})
    best = curves.best_altitude_m["FoV 30°, b=0.015"]
    lattice = Lattice(Field())
    level = lattice.altitudes_m()[best_sweep_level(lattice, SensorModel())]
    # The lattice's best level is the level nearest the continuous optimum.
    step = lattice.altitudes_m()[1] - lattice.altitudes_m()[0]
    assert abs(best - level) <= step / 2
    rate = curves.error_rates["b=0.015"]
    assert rate[0] < rate[-1] <= 0.5 and not np.isnan(rate).any()


def test_a_team_experiment_reports_in_the_papers_table_ii_layout(tmp_path):
    from tests.missions.experiments.conftest import QUICK

    path = tmp_path / "team.toml"
    team = '"team.uavs" = 2, "field.cells" = 60, "mission.steps" = 4'
    rules = '"team.fusion" = ["bayes", "weighted"]'
    path.write_text(
        f"""
[experiment]
title = "team"
seeds = 1
report = "fusion"
metrics = ["mse", "misalignment"]

[[grid]]
name = "none"
mission = "{QUICK.as_posix()}"
set = {{ {team}, "team.sharing" = "none" }}

[[grid]]
name = "metres"
mission = "{QUICK.as_posix()}"
set = {{ {team} }}
vary = {{ "team.sharing" = ["bs", "bm"], "team.comm_range_m" = [5, 25], {rules} }}

[[grid]]
name = "schedule"
mission = "{QUICK.as_posix()}"
set = {{ {team}, "team.sharing" = "bm" }}
vary = {{ "team.schedule" = ["sequential", "synchronous"] }}

[[paper]]
condition = "metres/sharing-bm_comm_range_m-25_fusion-bayes"
mse = 0.0011
"""
    )
    out = tmp_path / "exp"
    rows = run_spec(load_experiment(path), out, workers=2)
    text = (out / "REPORT.md").read_text()
    lines = text.splitlines()
    head = lines.index("| planner | rule | BS R=5 m | BM R=5 m | BS R=25 m | BM R=25 m |")
    bayes, weighted = lines[head + 2], lines[head + 3]
    assert bayes.startswith("| ig | bayes |") and weighted.startswith("| ig | weighted |")
    bm25 = next(
        r for r in rows[""] if r["condition"] == "metres/sharing-bm_comm_range_m-25_fusion-bayes"
    )
    assert bayes.endswith(f" ({fmt(0.0011)}) |") and fmt(bm25["mse"], 0.0) in bayes.split("|")[-2]
    schedules = [line for line in lines if line.startswith("| ig | BM, R=")]
    assert [line.split("|")[3].strip() for line in schedules] == ["sequential", "synchronous"]
    assert (out / "figures" / "team-unshared.png").is_file()
    assert (out / "figures" / "team-metres-bm-R25m.png").is_file()


def test_a_run_s_curves_are_its_team_rows_or_its_one_uav_s(tmp_path):
    from missions.experiments.report.curves import CURVE_METRICS, _run_curves

    header = "step,uav,entropy,mse,coverage,altitude_m,x_m,y_m,misalignment"
    team = tmp_path / "team.csv"
    team.write_text(
        f"{header}\n0,0,9.0,0.3,0.1,20,1,2,\n0,1,7.0,0.1,0.1,30,3,4,\n0,-1,8.0,0.2,0.1,25,,,0.5\n"
        "1,0,5.0,0.2,0.2,20,1,2,\n1,1,3.0,0.1,0.2,30,3,4,\n1,-1,4.0,0.15,0.2,25,,,0.25\n2,0,1.",
        encoding="utf-8",
    )  # its last line cut off, as an interrupted run may leave it
    curves = _run_curves(team)
    assert set(curves) == set(CURVE_METRICS)
    assert curves["entropy"].tolist() == [8.0, 4.0]
    assert curves["misalignment"].tolist() == [0.5, 0.25]
    assert curves["altitude_m"].tolist() == [25.0, 25.0]

    alone = tmp_path / "alone.csv"
    alone.write_text(f"{header}\n0,0,9.0,0.3,0.1,20,1,2,\n1,0,5.0,0.2,0.2,21,1,2,\n")
    curves = _run_curves(alone)
    assert curves["mse"].tolist() == [0.3, 0.2]
    assert np.isnan(curves["misalignment"]).all() and curves["misalignment"].size == 2
    assert _run_curves(tmp_path / "missing.csv") is None


def _cannot_draw(path):
    raise ValueError(f"no figure for {path.name}")


def test_figures_drawn_on_two_processes_are_the_ones_drawn_here(tmp_path):
    from missions.experiments.report.figures import Painter, plot_band_panels

    curves = {"a": np.linspace(1.0, 2.0, 12).reshape(3, 4), "b": np.ones((3, 4))}
    panels = [("mse", "mse", curves), ("coverage", "coverage", curves)]
    with Painter(1) as here:
        here.draw(plot_band_panels, tmp_path / "here.png", panels, title="t")
    with Painter(2) as there:
        for k in range(3):
            there.draw(plot_band_panels, tmp_path / f"there{k}.png", panels, title="t")
    drawn = (tmp_path / "here.png").read_bytes()
    for k in range(3):
        assert (tmp_path / f"there{k}.png").read_bytes() == drawn
        assert (tmp_path / f"there{k}.pdf").stat().st_size > 0

    with pytest.raises(ValueError, match=r"no figure for bad\.png"), Painter(2) as painter:
        painter.draw(plot_band_panels, tmp_path / "good.png", panels)
        painter.draw(_cannot_draw, tmp_path / "bad.png")
    assert (tmp_path / "good.png").is_file()
