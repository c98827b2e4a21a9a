"""Writing belief_steps.bin: through a ring too small for a step (the mission waits
for the recording process), with that process killed (the mission goes on and says
so), and no process left behind."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np
import pytest

from autonomy import kernels
from missions import belief_ring, belief_steps, belief_writer
from missions.belief_steps import BeliefHistory
from missions.belief_writer import BeliefStepsWriter
from missions.build import build_world
from missions.config import parse_mission
from tests.conftest import needs_kernel
from tests.missions.view.conftest import SMALL_TEAM, file_records, record_run


def _numpy_only(monkeypatch) -> None:
    """The recording as numpy makes it: the metric refresh keeps the bytes, the boxes
    go into the ring box by box, and the changes are taken, without the kernels."""
    monkeypatch.setattr(kernels, "byte_changes", None)
    monkeypatch.setattr(kernels, "ring_records", None)
    monkeypatch.setattr(kernels, "COMPILED_METRICS", False)


@pytest.mark.parametrize("compiled", [True, False])
def test_a_ring_smaller_than_a_step_still_records_every_step(tmp_path, monkeypatch, compiled):
    # Two maps per UAV and the truth, handed over only when the ring is full: the
    # mission then waits for the process, again and again. The bytes are the same
    # with the kernels (where they are built) and with numpy.
    if not compiled:
        _numpy_only(monkeypatch)
    monkeypatch.setattr(belief_ring, "_MIN_BYTES", 0)
    monkeypatch.setattr(belief_writer, "_BATCH_S", 3600.0)
    waits = []
    real = belief_writer.BeliefStepsWriter._sink_waits

    def counted(self):
        waits.append(1)
        return real(self)

    monkeypatch.setattr(belief_writer.BeliefStepsWriter, "_sink_waits", counted)
    mission = SMALL_TEAM | {"mission": {"steps": 30, "seed": 4}}
    mission["team"] = SMALL_TEAM["team"] | {"fusion": "weighted"}  # whole maps a round
    maps, _ = record_run(tmp_path / "run", mission)
    assert waits, "the ring never filled: the test did not test waiting"
    history = BeliefHistory(tmp_path / "run" / belief_steps.FILE_NAME)
    assert history.steps_done == 30
    for k in range(31):
        np.testing.assert_array_equal(history.beliefs_at(k), maps[k], err_msg=f"step {k}")
    history.close()


def _sink_children() -> list[int]:
    """Our child processes that are recording processes (Linux's /proc)."""
    me, found = os.getpid(), []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            cmdline = (stat.parent / "cmdline").read_bytes()
        except OSError:
            continue
        if int(fields[1]) == me and b"_belief_sink.py" in cmdline:
            found.append(int(stat.parent.name))
    return found


def test_a_dead_recording_process_leaves_the_mission_going(tmp_path):
    world = build_world(parse_mission(SMALL_TEAM))
    agents = world.team.agents
    path = tmp_path / belief_steps.FILE_NAME
    before = set(_sink_children())
    writer = BeliefStepsWriter(path, world.terrain, len(agents))
    writer.step(0, agents)
    (pid,) = set(_sink_children()) - before
    os.kill(pid, signal.SIGKILL)
    for step in range(1, 40):  # far more than a pipe's buffer: writes fail, quietly
        writer.step(step, agents)
    error = writer.close()
    assert error is not None and str(path) in error and "incomplete" in error


@pytest.mark.parametrize("compiled", [True, False])
def test_a_box_with_steps_stops_the_recording_and_says_so(tmp_path, monkeypatch, compiled):
    # No mission makes one; should one come, the file keeps the steps before it and
    # close() names the box, with the kernels and without.
    if not compiled:
        _numpy_only(monkeypatch)
    world = build_world(parse_mission(SMALL_TEAM))
    agents = world.team.agents
    path = tmp_path / belief_steps.FILE_NAME
    writer = BeliefStepsWriter(path, world.terrain, len(agents))
    writer.step(0, agents)
    monkeypatch.setattr(agents[1].metrics, "take_changed", lambda: [(slice(0, 4, 2), slice(0, 4))])
    writer.step(1, agents)
    writer.step(2, agents)
    error = writer.close()
    assert error == (
        f"{path}: incomplete: a changed box with steps, "
        "(slice(0, 4, 2), slice(0, 4, None)), cannot be recorded"
    )
    history = BeliefHistory(path)
    assert history.steps_done == 0  # step 0 whole; nothing of step 1 is written
    history.close()


def test_a_run_leaves_no_recording_process_behind(tmp_path):
    before = _sink_children()
    record_run(tmp_path / "run", SMALL_TEAM)
    assert _sink_children() == before
    history = BeliefHistory(tmp_path / "run" / belief_steps.FILE_NAME)
    assert history.steps_done == 12
    history.close()


def test_a_failure_writing_the_final_files_still_waits_for_the_recording(tmp_path, monkeypatch):
    from missions.run_folder import RunFolder

    writers = []
    real_init = BeliefStepsWriter.__init__

    def kept(self, *args):
        real_init(self, *args)
        writers.append(self)

    def full_disk(self):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(BeliefStepsWriter, "__init__", kept)
    monkeypatch.setattr(RunFolder, "_write_beliefs", full_disk)
    with pytest.raises(OSError, match="No space left"):
        record_run(tmp_path / "run", SMALL_TEAM)
    (writer,) = writers
    assert writer._sink.returncode == 0  # waited for: it finished its file
    with pytest.raises(OSError):  # and its shared memory is let go
        os.fstat(writer._ring_fd)
    history = BeliefHistory(tmp_path / "run" / belief_steps.FILE_NAME)
    assert history.steps_done == 12  # every step written before the failure
    history.close()


def _records(path: Path) -> list[tuple[tuple[int, ...], bytes]]:
    """Every record of a belief_steps.bin: its head's fields and its payload."""
    import zstandard

    header, records = file_records(path)
    assert header["version"] == belief_steps.VERSION == 2
    unzstd = zstandard.ZstdDecompressor().decompress
    return [(fields, unzstd(payload) if payload else b"") for fields, payload in records]


@pytest.mark.parametrize("compiled", [True, False])
def test_a_record_holds_only_the_box_of_the_bytes_that_changed(tmp_path, monkeypatch, compiled):
    # A team fusing whole maps changes every cell a little each round, and many
    # cells' bytes not at all: each record is the smallest box of changed bytes (or
    # its box, where that would cut less than a quarter), the same with the kernels
    # and with numpy, and the steps read back.
    if not compiled:
        _numpy_only(monkeypatch)
    mission = SMALL_TEAM | {"mission": {"steps": 20, "seed": 4}}
    mission["team"] = SMALL_TEAM["team"] | {"fusion": "weighted"}
    maps, _ = record_run(tmp_path / "run", mission)
    path = tmp_path / "run" / belief_steps.FILE_NAME
    records = [(f, p) for f, p in _records(path) if f[1] >= 0 and f[0] > 0]
    assert records
    cells = 0
    for fields, payload in records:
        r0, r1, c0, c1 = fields[2:6]
        if r1 <= r0 or c1 <= c0:
            assert payload == b""
            continue
        change = np.frombuffer(payload, np.uint8).reshape(r1 - r0, c1 - c0)
        rows, cols = np.nonzero(change)
        tight = (np.ptp(rows) + 1) * (np.ptp(cols) + 1) if rows.size else 0
        # Tight, or cut by less than a quarter (not worth moving the bytes).
        assert tight == change.size or 4 * tight > 3 * change.size, f"record {fields}"
        cells += change.size
    # Without tightening each record would be a whole map (weighted fusion).
    assert cells < 0.5 * len(records) * maps[0][0].size
    history = BeliefHistory(path)
    for k in range(21):
        np.testing.assert_array_equal(history.beliefs_at(k), maps[k], err_msg=f"step {k}")
    history.close()


@needs_kernel
def test_the_kernels_write_numpys_records(tmp_path, monkeypatch):
    assert kernels.byte_changes is not None and kernels.COMPILED_METRICS  # built here
    assert kernels.ring_records is not None
    mission = SMALL_TEAM | {"mission": {"steps": 8, "seed": 5}}
    mission["team"] = SMALL_TEAM["team"] | {"fusion": "consensus"}
    record_run(tmp_path / "compiled", mission)
    _numpy_only(monkeypatch)
    record_run(tmp_path / "numpy", mission)
    assert _records(tmp_path / "compiled" / belief_steps.FILE_NAME) == _records(
        tmp_path / "numpy" / belief_steps.FILE_NAME
    )


@needs_kernel
def test_the_recording_process_loads_the_kernel_without_numpy(tmp_path):
    # It runs without site and imports neither autonomy nor numpy: the kernel comes
    # from the module's file the writer gives it.
    import subprocess
    import sys

    sink = Path(belief_writer.__file__).with_name("_belief_sink.py")
    code = (
        f"import sys; sys.path.insert(0, {str(sink.parent)!r}); "
        "from _belief_sink import kernel_changes; "
        f"f = kernel_changes({belief_writer._kernel_file()!r}); "
        "box = bytearray([5, 5, 5, 9]); held = bytearray([5, 5, 5, 5]); "
        "print(f.__name__, f(box, held, 2, 0, 2, 0, 2), list(box[:1]), list(held), "
        "'numpy' in sys.modules, 'autonomy' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-I", "-S", "-c", code], capture_output=True, text=True, check=True
    ).stdout.split(maxsplit=1)
    assert out == ["byte_changes", "(1, 2, 1, 2) [4] [5, 5, 5, 9] False False\n"]
