"""Experiment files: the built-in ones and the errors a bad one gets."""

import pytest

from missions.config import MissionError
from missions.experiments import builtin_names, load_experiment, plan_runs


def test_the_builtin_experiments_are_the_papers_tables_and_figures():
    assert builtin_names() == ["all", "fig1", "fig4", "table1", "table2"]
    counts = {n: len(plan_runs(load_experiment(n), seeds=2)) for n in builtin_names()}
    # table1: 3 terrains × 3 planners; fig4: 4 weights; table2: 2 planners × (2
    # schedules + none + 2 sharings × 2 ranges × 7 rules × 2 meanings of R); fig1 has
    # no runs.
    assert counts == {
        "table1": 9 * 2,
        "fig4": 4 * 2,
        "table2": 2 * (2 + 1 + 2 * 2 * 7 * 2) * 2,
        "fig1": 0,
        "all": (9 + 4 + 118) * 2,
    }
    table2 = plan_runs(load_experiment("table2"), seeds=1)
    schedules = {t.config.team.schedule for t in table2 if t.condition.startswith("schedule/")}
    assert schedules == {"sequential", "synchronous"}
    box = [t for t in table2 if t.condition.startswith("box/")]
    assert {t.config.team.comm_metric for t in box} == {"lattice-box"}
    assert {t.config.team.comm_range_steps for t in box} == {5, 25}
    assert {t.config.team.fusion for t in box} == {
        "bayes", "weighted", "consensus", "log_odds", "covariance_intersection",
        "confidence_weighted", "dempster_shafer",
    }  # fmt: skip


def test_every_paper_value_of_the_builtins_names_a_condition_that_runs():
    for name in builtin_names():
        spec = load_experiment(name)
        for leaf in spec.leaves():
            labels = {t.condition for t in plan_runs(leaf, seeds=1)}
            for pv in leaf.paper:
                assert any(pv.matches(label) for label in labels), (name, pv.condition)


def test_runs_are_seeded_from_the_first_seed_and_carry_their_whole_config(tiny_experiment):
    tasks = plan_runs(load_experiment(tiny_experiment()), seeds=3, first_seed=7)
    assert [(t.condition, t.seed) for t in tasks[:3]] == [("small/kind-ig", s) for s in (7, 8, 9)]
    assert all(t.config.mission.seed == t.seed for t in tasks)
    assert {t.config.planner.kind for t in tasks} == {"ig", "random"}
    assert all(t.config.field.cells == 60 for t in tasks)
    assert str(tasks[0].run_dir) == "small/kind-ig/seed7"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[experiment]\nseeds = 0\n[[grid]]\nname='a'\nmission='m.toml'\n", r"seeds = 0"),
        ("[experiment]\nreport = 'pie'\n", r"report = 'pie'"),
        ("[experiment]\ncolour = 1\n", r"unknown key 'colour'"),
        ("[experiment]\n", r"at least one \[\[grid\]\]"),
        ("[experiment]\n[[grid]]\nname='a'\nmission='nowhere.toml'\n", r"no such file"),
        ("[experiment]\n[[grid]]\nname='a/b'\nmission='m.toml'\n", r"without '/'"),
        ("[experiment]\n[[grid]]\nname='a'\nmission='m.toml'\nvary={planner=['ig']}\n",
         r"'planner' is not section.key"),
        ("[experiment]\n[[grid]]\nname='a'\nmission='m.toml'\nvary={'planner.kind'=[]}\n",
         r"non-empty list"),
        ("[mission]\nsteps = 3\n", r"no \[experiment\] table"),
    ],
)  # fmt: skip
def test_a_bad_experiment_file_names_the_key_and_value(tmp_path, text, match):
    (tmp_path / "m.toml").write_text("[mission]\nsteps = 1\n")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(MissionError, match=match):
        load_experiment(path)


def test_a_bad_value_in_a_grid_fails_before_any_run(tiny_experiment):
    spec = load_experiment(tiny_experiment())
    with pytest.raises(MissionError, match=r"sensor\.fov_deg"):
        plan_runs(spec, base_overrides=["sensor.fov_deg=500"])


def test_an_unknown_name_lists_the_builtins():
    with pytest.raises(MissionError, match=r"table1.*table2"):
        load_experiment("table9")
