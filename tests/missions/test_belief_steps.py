"""belief_steps.bin: every step's maps written by a run and read back, also while it
grows, after a crash, and cut anywhere."""

from __future__ import annotations

import struct
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from missions import _belief_sink, belief_steps
from missions.belief_steps import BeliefHistory, quantise
from tests.missions.view.conftest import SMALL_TEAM, file_records, record_run


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("steps") / "run"
    maps, footprints = record_run(out, SMALL_TEAM)
    return out / belief_steps.FILE_NAME, maps, footprints


def test_every_step_reads_back_as_it_was_run(recorded):
    path, maps, footprints = recorded
    history = BeliefHistory(path)
    assert history.steps_done == len(maps) - 1 == SMALL_TEAM["mission"]["steps"]
    assert history.uavs == 2 and history.shape == (80, 80)
    for k in (0, 5, 1, 12, 7, 11, 3):  # out of order: key frames and replays
        np.testing.assert_array_equal(history.beliefs_at(k), maps[k], err_msg=f"step {k}")
    assert history.footprints == [[tuple(f) for f in step] for step in footprints]
    with pytest.raises(IndexError, match="steps 0 … 12"):
        history.beliefs_at(13)
    history.close()


def test_truth_is_recorded_and_boxes_keep_the_file_small(recorded):
    path, maps, _ = recorded
    truth = np.load(path.parent / "belief_final.npz")["truth"]
    history = BeliefHistory(path)
    np.testing.assert_array_equal(history.truth, quantise(truth))
    whole_maps = len(maps) * maps[0].size  # one byte a cell, every map every step
    assert path.stat().st_size < 0.5 * whole_maps
    history.close()


def test_quantise_gives_the_level_among_256_equal_intervals():
    p = np.array([[0.0, 1e-12, 0.999 / 256, 1.001 / 256, 0.4999, 0.5, 1 - 1e-12, 1.0]])
    np.testing.assert_array_equal(quantise(p), [[0, 0, 0, 1, 127, 128, 255, 255]])
    edges = np.arange(256) / 256  # every level's lower edge is in that level
    np.testing.assert_array_equal(quantise(edges), np.arange(256))
    levels = np.random.default_rng(0).random((50, 40))
    np.testing.assert_array_equal(quantise(levels), np.floor(256 * levels))


def test_a_file_cut_anywhere_shows_only_whole_steps(recorded, tmp_path):
    path, maps, _ = recorded
    data = path.read_bytes()
    cut_path = tmp_path / "cut.bin"
    seen = set()
    for cut in np.linspace(400, len(data), 23).astype(int):
        cut_path.write_bytes(data[:cut])
        history = BeliefHistory(cut_path)
        k = history.steps_done
        seen.add(k)
        if k >= 0:
            np.testing.assert_array_equal(history.beliefs_at(k), maps[k])
        assert len(history.footprints) == k + 1
        history.close()
    assert len(seen) > 5  # the cuts fell inside many steps


def test_a_growing_file_is_followed_step_by_step(recorded, tmp_path):
    path, maps, _ = recorded
    data = path.read_bytes()
    grow = tmp_path / "grow.bin"
    grow.write_bytes(data[:300])  # the header and part of the truth
    history = BeliefHistory(grow)
    done = [history.steps_done]
    with open(grow, "ab") as f:
        for start in range(300, len(data), 997):
            f.write(data[start : start + 997])
            f.flush()
            done.append(history.poll())
    assert done[0] == -1 and done[-1] == len(maps) - 1
    assert done == sorted(done)
    np.testing.assert_array_equal(history.beliefs_at(4), maps[4])
    np.testing.assert_array_equal(history.beliefs_at(done[-1]), maps[-1])
    history.close()


def test_a_mission_that_dies_keeps_every_step_it_sent(tmp_path):
    """The writer's process outlives a mission killed without any clean-up, and writes
    every step handed over to it (steps are handed over at least every 10 ms)."""
    out = tmp_path / "crashed"
    script = textwrap.dedent(
        f"""
        import os
        import time
        from lattice_sim.simulator import simulate
        from missions.config import parse_mission
        from missions.run_folder import RunFolder
        run = RunFolder.create(parse_mission({SMALL_TEAM!r}), __import__("pathlib").Path(
            {str(out)!r}), overwrite=False, tool="test", plots=False)
        w = run.world
        def on_step(done):
            if done.step == 3:
                time.sleep(0.1)  # step 3 is then handed over with the steps before it
            run.step(done)
            if done.step == 3:
                os._exit(9)  # no finish, no close: as a crash
        simulate(w.team, w.camera, w.lattice, 12, camera_rngs=w.streams.cameras,
                 on_step=on_step)
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=60)
    assert proc.returncode == 9, proc.stderr.decode()
    history = None
    for _ in range(100):  # the writer finishes on its own, a moment later
        history = BeliefHistory(out / belief_steps.FILE_NAME)
        if history.steps_done == 3:
            break
        history.close()
        subprocess.run(["sleep", "0.05"], check=True)
    assert history is not None and history.steps_done == 3
    assert history.beliefs_at(3).shape == (2, 80, 80)
    history.close()


def test_the_sink_speaks_the_same_format():
    assert _belief_sink.RECORD.format == belief_steps.RECORD.format
    assert _belief_sink.STEP_END == belief_steps.STEP_END


def test_not_a_belief_steps_file(tmp_path):
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"PK\x03\x04" + struct.pack("<I", 7))
    with pytest.raises(ValueError, match="not a belief-steps file"):
        BeliefHistory(bad)


def _rewritten(path, out, version, recompress):
    """``path`` as a file of another version: its header's version and every payload
    recompressed (``recompress(raw) -> payload``)."""
    import json

    import zstandard

    header, records = file_records(path)
    head = json.dumps(header | {"version": version}).encode()
    parts = [belief_steps.MAGIC, struct.pack("<I", len(head)), head]
    for fields, payload in records:
        if payload:
            payload = recompress(zstandard.ZstdDecompressor().decompress(payload))
        parts += [belief_steps.RECORD.pack(*fields[:-1], len(payload)), payload]
    out.write_bytes(b"".join(parts))
    return out


def test_a_version_1_file_of_zlib_payloads_still_reads(recorded, tmp_path):
    import zlib

    path, maps, _ = recorded
    old = _rewritten(path, tmp_path / "v1.bin", 1, zlib.compress)
    history = BeliefHistory(old)
    assert history.steps_done == len(maps) - 1
    for k in range(len(maps)):
        np.testing.assert_array_equal(history.beliefs_at(k), maps[k], err_msg=f"step {k}")
    history.close()


def test_a_file_of_a_newer_version_is_refused_with_what_to_do(recorded, tmp_path):
    path, _, _ = recorded
    newer = _rewritten(path, tmp_path / "v3.bin", 3, lambda raw: raw)
    with pytest.raises(ValueError, match=r"version 3, not one this uavsense reads \(1, 2\)"):
        BeliefHistory(newer)
