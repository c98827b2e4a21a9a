import time

import numpy as np

from lattice_sim.simulator import simulate
from missions.build import build_world
from missions.config import parse_mission


def small_world(**mapping):
    return build_world(
        parse_mission({"field": {"cells": 80}, "mission": {"steps": 20}, "mapping": mapping})
    )


def test_simulate_calls_back_every_step_and_times_only_the_loop():
    world = small_world()
    seen = []
    spent = [0.0]

    def slow_writer(done):
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < 0.005:  # stands in for file output
            pass
        spent[0] += time.perf_counter() - t0
        seen.append((done.step, done.states[0].pose))

    t0 = time.perf_counter()
    res = simulate(
        world.team,
        world.camera,
        world.lattice,
        20,
        camera_rngs=world.streams.cameras,
        on_step=slow_writer,
    )
    total = time.perf_counter() - t0
    assert [s for s, _ in seen] == list(range(21))
    assert res.steps == 20
    assert res.loop_s <= total - spent[0] + 1e-3
    assert res.ms_per_step == 1e3 * res.loop_s / 20


def test_incremental_metrics_match_a_full_recomputation_in_every_mode():
    for mapping in (
        {"lbp": "reference", "weights": "biased"},
        {"lbp": "evidence", "weights": "biased", "region": "margin"},
        {"lbp": "reference", "weights": "adaptive", "normalisation": "tanh"},
    ):
        world = small_world(**mapping)
        simulate(world.team, world.camera, world.lattice, 20, camera_rngs=world.streams.cameras)
        agent = world.team.agents[0]
        h, m, c = agent.metrics.exact()
        # Per-cell entropies are float32: within 1e-6 relative (RunningMetrics).
        assert np.isclose(agent.metrics.entropy, h, rtol=1e-6, atol=0.0)
        assert np.isclose(agent.metrics.mse, m, rtol=1e-9, atol=0.0)
        assert agent.metrics.coverage == c
