"""Animations of real run folders, read back: frame counts, sizes, and pixels that are
the recorded bytes in the palette's colours."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from missions.belief_steps import BeliefHistory
from missions.config import MissionError, parse_mission
from missions.sim import run_sim
from missions.view import animate
from missions.view.animate import TRACK_COLOURS, AnimationInfo, export_animation
from missions.view.palette import colour, lut

STEPS = 6
SOLO = {"mission": {"steps": STEPS, "seed": 1}, "field": {"cells": 100, "size_m": 12.5}}
# 99 cells at scale 3 make odd panel sides: the frame must be padded to even ones.
TEAM = {
    "mission": {"steps": STEPS, "seed": 1},
    "field": {"cells": 99, "size_m": 12.375},
    "team": {"uavs": 2, "start": "random", "sharing": "bm"},
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    out = {}
    for name, mission in (("solo", SOLO), ("team", TEAM)):
        out[name] = tmp_path_factory.mktemp(name) / "run"
        run_sim(parse_mission(mission), out[name], plots=False)
    return out


def _gif_frames(path: Path) -> list[np.ndarray]:
    with Image.open(path) as im:
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB")))
    return frames


def _check_panel(frame: np.ndarray, box: tuple[int, ...], q: np.ndarray, scale: int,
                 drawn: set[tuple[int, ...]]) -> None:  # fmt: skip
    """The panel shows ``q`` cell for cell, but where the drawing (colours ``drawn``) is."""
    left, top, right, bottom = box
    expected = colour(q).repeat(scale, 0).repeat(scale, 1)
    got = frame[top:bottom, left:right]
    assert got.shape == expected.shape
    same = (got == expected).all(axis=2)
    assert same.mean() > 0.9
    assert {tuple(int(v) for v in px) for px in got[~same]} <= drawn


def test_gif_has_a_frame_per_step_of_even_size(runs, tmp_path):
    calls = []
    info = export_animation(
        runs["solo"], tmp_path / "solo.gif", progress=lambda *a: calls.append(a)
    )
    assert isinstance(info, AnimationInfo)
    assert info.frames == STEPS + 1 and info.fps == 10.0
    assert info.scale == 3  # 100 cells → panels of 300 pixels
    assert calls == [(k, STEPS + 1) for k in range(1, STEPS + 2)]
    with Image.open(info.path) as im:
        assert im.n_frames == STEPS + 1
        assert im.size == (info.width_px, info.height_px)
        assert im.info["duration"] == 100 and im.info["loop"] == 0
    assert info.width_px % 2 == 0 and info.height_px % 2 == 0
    assert len(info.panels) == 2


def test_gif_pixels_are_the_recorded_bytes(runs, tmp_path):
    info = export_animation(runs["team"], tmp_path / "team.gif", scale=3)
    assert (info.width_px, info.height_px) == (908, 336)  # 907 × 335, padded
    frames = _gif_frames(info.path)
    history = BeliefHistory(runs["team"] / "belief_steps.bin")
    try:
        assert len(np.unique(history.beliefs_at(STEPS)[0])) > 10  # maps worth checking
        for k in (0, 3, STEPS):
            maps = history.beliefs_at(k)
            _check_panel(frames[k], info.panels[0], history.truth, 3, set(TRACK_COLOURS[:2]))
            for uav in (0, 1):
                _check_panel(frames[k], info.panels[uav + 1], maps[uav], 3, {TRACK_COLOURS[uav]})
        left, top, right, bottom = info.panels[1]
        assert not np.array_equal(
            frames[0][top:bottom, left:right], frames[STEPS][top:bottom, left:right]
        )
    finally:
        history.close()


@pytest.mark.parametrize(("every", "steps"), [(2, [0, 2, 4, 6]), (4, [0, 4, 6]), (10, [0, 6])])
def test_every_keeps_the_last_step(runs, tmp_path, every, steps):
    info = export_animation(runs["solo"], tmp_path / "every.gif", every=every)
    assert info.frames == len(steps)
    frames = _gif_frames(info.path)
    assert len(frames) == len(steps)
    history = BeliefHistory(runs["solo"] / "belief_steps.bin")
    try:
        for frame, k in zip(frames, steps, strict=True):
            _check_panel(frame, info.panels[1], history.beliefs_at(k)[0], 3, {TRACK_COLOURS[0]})
    finally:
        history.close()


def test_mp4_has_a_frame_per_step(runs, tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    info = export_animation(runs["team"], tmp_path / "team.mp4", scale=3, fps=5)
    assert info.frames == STEPS + 1
    assert imageio_ffmpeg.count_frames_and_secs(str(info.path))[0] == STEPS + 1
    reader = imageio_ffmpeg.read_frames(str(info.path))
    try:
        meta = next(reader)
        assert meta["size"] == (info.width_px, info.height_px) == (908, 336)
        assert meta["fps"] == 5
        first = np.frombuffer(next(reader), np.uint8).reshape(info.height_px, info.width_px, 3)
    finally:
        reader.close()
    # Lossy, but the truth panel is the truth's colours to within the encoding.
    left, top, right, bottom = info.panels[0]
    history = BeliefHistory(runs["team"] / "belief_steps.bin")
    expected = colour(history.truth).repeat(3, 0).repeat(3, 1).astype(float)
    history.close()
    assert np.abs(first[top:bottom, left:right] - expected).mean() < 8


def test_gif_palette_keeps_the_commonest_bytes_when_there_are_too_many():
    # Byte b on b + 1 pixels and the ten drawing colours once: 266 ids, so the ten
    # rarest bytes (0 … 9) take the colour of byte 10, and every other id stays exact.
    table = animate._colour_table()
    ids = np.concatenate([np.repeat(np.arange(256), np.arange(1, 257)), np.arange(256, 266)])
    ids = np.pad(ids, (0, 33 * 1000 - len(ids)), constant_values=128).reshape(33, 1000)
    ids = ids.astype(np.uint16)
    img = animate._gif_frame(ids, table)
    assert img.mode == "P" and len(img.getpalette() or []) <= 256 * 3
    rgb = np.asarray(img.convert("RGB"))
    expected = table[np.where(ids < 10, 10, ids)]
    assert np.array_equal(rgb, expected)
    assert not np.array_equal(lut()[0], lut()[10])


def test_wrong_suffix_is_refused(runs, tmp_path):
    with pytest.raises(MissionError, match=r"out\.avi: give a \.gif or \.mp4 file"):
        export_animation(runs["solo"], tmp_path / "out.avi")
    assert not (tmp_path / "out.avi").exists()


@pytest.mark.parametrize(
    ("option", "message"),
    [({"every": 0}, "every 0"), ({"fps": 0.0}, "fps 0.0"), ({"scale": 0}, "scale 0")],
)
def test_bad_values_are_refused(runs, tmp_path, option, message):
    with pytest.raises(MissionError, match=message):
        export_animation(runs["solo"], tmp_path / "out.gif", **option)


def test_run_without_recording_is_refused(runs, tmp_path):
    old = tmp_path / "old"
    shutil.copytree(runs["solo"], old)
    (old / "belief_steps.bin").unlink()
    with pytest.raises(MissionError, match=r"no belief_steps\.bin.*run the mission again"):
        export_animation(old, tmp_path / "out.gif")
    assert not (tmp_path / "out.gif").exists()
    with pytest.raises(MissionError, match="not a run folder"):
        export_animation(tmp_path, tmp_path / "out.gif")


def test_run_without_steps_is_refused(runs, tmp_path):
    empty = tmp_path / "empty"
    shutil.copytree(runs["solo"], empty)
    for table in ("metrics.csv", "trajectory.csv"):
        header = (empty / table).read_text().splitlines()[0]
        (empty / table).write_text(header + "\n")
    with pytest.raises(MissionError, match="no step recorded"):
        export_animation(empty, tmp_path / "out.mp4")


def test_mp4_without_imageio_ffmpeg_says_what_to_install(runs, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails
    with pytest.raises(MissionError, match=r"pip install 'uavsense\[video\]'"):
        export_animation(runs["solo"], tmp_path / "out.mp4")


def test_ffmpeg_failing_gives_its_error(runs, tmp_path, monkeypatch):
    pytest.importorskip("imageio_ffmpeg")
    monkeypatch.setattr(animate, "_encoder", lambda exe: ["no_such_encoder"])
    with pytest.raises(MissionError, match=r"ffmpeg failed.*no_such_encoder"):
        export_animation(runs["solo"], tmp_path / "out.mp4")
    assert list(tmp_path.iterdir()) == []
