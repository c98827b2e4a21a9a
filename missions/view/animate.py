"""A run folder as an animation: one frame per recorded step, as a GIF or an MP4.

A frame is a row of panels, the ground truth then each UAV's belief, under a title
strip (the mission, the step, each UAV's altitude). Each UAV's track so far and its
latest footprint are drawn on its panel, and every UAV's on the truth panel. Panel
pixel ``(r, c)`` at scale ``s`` shows cell ``(r // s, c // s)`` in
:func:`missions.view.palette.colour`, so a pixel's colour gives back the recorded byte
(in a GIF exactly while a frame has at most 256 colours; an MP4 is lossy).

A frame is built as colour ids first (bytes 0…255 the map colours, 256… the drawing's
colours): the GIF's palette then comes from the ids, never from quantising RGB.
"""

from __future__ import annotations

import contextlib
import importlib
import math
import subprocess
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from missions.atomic import replacing
from missions.config import MissionError
from missions.view import palette
from missions.view.run_data import RunData

__all__ = ["BACKGROUND", "TEXT", "TRACK_COLOURS", "AnimationInfo", "export_animation"]

FORMATS = (".gif", ".mp4")
MIN_PANEL_PX = 300
GAP_PX = 4
LINE_PX = 14
TITLE_PX = 2 * LINE_PX + 6
BACKGROUND = (32, 32, 32)
TEXT = (240, 240, 240)
TRACK_COLOURS = palette.UAV_COLOURS  # the page's: UAV i takes i mod 8
# The drawing's values on the overlay layer (0: the map shows); colour id = 255 + value.
_BG, _TEXT, _UAV0 = 1, 2, 3

Box = tuple[int, int, int, int]  # left, top, right, bottom (exclusive) pixel


@dataclass(frozen=True)
class AnimationInfo:
    """What :func:`export_animation` wrote.

    Attributes
    ----------
    path : Path
    frames, width_px, height_px : int
    fps : float
    scale : int
        Pixels per cell side.
    panels : tuple of Box
        Where each panel lies in a frame, ``(left, top, right, bottom)`` pixels: the
        truth first, then UAV 0, 1 …
    """

    path: Path
    frames: int
    width_px: int
    height_px: int
    fps: float
    scale: int = 1
    panels: tuple[Box, ...] = ()


def _colour_table() -> np.ndarray:
    extra = np.array([BACKGROUND, TEXT, *TRACK_COLOURS], np.uint8)
    return np.vstack([palette.lut(), extra])


def _uav_value(uav: int) -> int:
    return _UAV0 + uav % len(TRACK_COLOURS)


class _Frames:
    """Renders the frames of one run folder as colour-id images."""

    def __init__(self, data: RunData, scale: int) -> None:
        assert data.history is not None
        self.data, self.history, self.s = data, data.history, scale
        rows, cols = self.history.shape
        self.panel_w, self.panel_h = cols * scale, rows * scale
        n = self.history.uavs + 1
        width = GAP_PX + n * (self.panel_w + GAP_PX)
        height = TITLE_PX + self.panel_h + GAP_PX
        # Even sides: MP4's yuv420p halves both.
        self.width, self.height = width + width % 2, height + height % 2
        self.panels = tuple(
            (x, TITLE_PX, x + self.panel_w, TITLE_PX + self.panel_h)
            for x in (GAP_PX + i * (self.panel_w + GAP_PX) for i in range(n))
        )
        self._base = np.full((self.height, self.width), 255 + _BG, np.uint16)
        self._put(self._base, 0, self.history.truth)
        self._tracks = self._pixel_tracks(data.facts.size_m / data.facts.cells)
        self._font = ImageFont.load_default()

    def _put(self, ids: np.ndarray, panel: int, q: np.ndarray) -> None:
        left, top, right, bottom = self.panels[panel]
        ids[top:bottom, left:right] = q.repeat(self.s, 0).repeat(self.s, 1)

    def _pixel_tracks(self, cell_m: float) -> np.ndarray:
        """Each UAV's position at each step in panel pixels: (uavs, steps, 2) of x, y
        (NaN where unknown)."""
        steps = self.data.steps
        en = np.array([[(u["east_m"], u["north_m"]) for u in row["uavs"]] for row in steps], float)
        x = en[..., 0] * (self.s / cell_m)
        y = (self.data.facts.size_m - en[..., 1]) * (self.s / cell_m)
        # A photo from the field's edge lies on the panel's last pixel, not past it.
        xy = np.stack([np.clip(x, 0, self.panel_w - 1), np.clip(y, 0, self.panel_h - 1)], -1)
        return xy.transpose(1, 0, 2)

    def ids(self, step: int) -> np.ndarray:
        """The frame of ``step``: colour ids, uint16, shape (height, width)."""
        ids = self._base.copy()
        for i, q in enumerate(self.history.beliefs_at(step)):
            self._put(ids, i + 1, q)
        layer = Image.new("L", (self.width, self.height), 0)
        draw = ImageDraw.Draw(layer)
        draw.fontmode = "1"  # no antialiasing: every pixel is one colour id
        self._title(draw, step)
        for i in range(self.history.uavs):
            self._uav(draw, i, step, self.panels[0])
            self._uav(draw, i, step, self.panels[i + 1])
        drawn = np.asarray(layer).astype(np.uint16)
        return np.where(drawn > 0, drawn + 255, ids)

    def _title(self, draw: ImageDraw.ImageDraw, step: int) -> None:
        facts, font = self.data.facts, self._font
        title = f"{facts.name}  ·  step {step} / {facts.steps_planned}"
        draw.text((GAP_PX, 3), title, fill=_TEXT, font=font)
        draw.text((self.panels[0][0], 3 + LINE_PX), "ground truth", fill=_TEXT, font=font)
        for i, uav in enumerate(self.data.steps[step]["uavs"]):
            alt = uav["altitude_m"]
            label = f"UAV {i}  ·  altitude " + ("–" if alt is None else f"{alt:.1f} m")
            draw.text((self.panels[i + 1][0], 3 + LINE_PX), label, fill=_uav_value(i), font=font)

    def _uav(self, draw: ImageDraw.ImageDraw, uav: int, step: int, panel: Box) -> None:
        """UAV ``uav``'s track up to ``step`` and its latest footprint, on ``panel``."""
        left, top = panel[0], panel[1]
        value, width = _uav_value(uav), min(3, max(1, self.s // 2))
        pts = self._tracks[uav][: step + 1]
        xy = [(left + x, top + y) for x, y in pts[~np.isnan(pts).any(axis=1)].tolist()]
        if len(xy) > 1:
            draw.line(xy, fill=value, width=width)
        if xy:
            x, y, r = *xy[-1], width + 1
            draw.ellipse((x - r, y - r, x + r, y + r), fill=value)
        r0, r1, c0, c1 = self.history.footprints[step][uav]
        if r1 > r0 and c1 > c0:
            s = self.s
            box = (left + c0 * s, top + r0 * s, left + c1 * s - 1, top + r1 * s - 1)
            draw.rectangle(box, outline=value, width=width)


def _gif_frame(ids: np.ndarray, table: np.ndarray) -> Image.Image:
    """A palette image of colour ids: exact while at most 256 ids are used; beyond,
    the rarest map bytes take the colour of the nearest byte kept (the drawing's stay)."""
    counts = np.bincount(ids.ravel(), minlength=len(table))
    used = np.flatnonzero(counts)
    if len(used) > 256:
        maps, drawing = used[used < 256], used[used >= 256]
        # Keeping the most common bytes keeps the most pixels exact.
        keep = np.sort(maps[np.argsort(counts[maps], kind="stable")[len(drawing) - 256 :]])
        hi = np.clip(np.searchsorted(keep, maps), 0, len(keep) - 1)
        lo = np.clip(hi - 1, 0, len(keep) - 1)
        nearer = np.where(maps - keep[lo] <= keep[hi] - maps, keep[lo], keep[hi])
        remap = np.arange(len(table))
        remap[maps] = nearer
        ids, used = np.take(remap, ids), np.concatenate([keep, drawing])
    index = np.zeros(len(table), np.uint8)
    index[used] = np.arange(len(used))
    height, width = ids.shape
    img = Image.frombytes("P", (width, height), np.take(index, ids).tobytes())
    img.putpalette(table[used].tobytes())
    return img


def _write_gif(frames: Iterator[Image.Image], path: Path, fps: float) -> None:
    # Pillow takes the frames as they come, but holds them all until the file is written.
    first = next(frames)
    first.save(path, "GIF", save_all=True, append_images=frames, duration=1000 / fps, loop=0)


def _ffmpeg() -> str:
    try:
        imageio_ffmpeg = importlib.import_module("imageio_ffmpeg")
    except ImportError:
        raise MissionError(
            "MP4 export needs ffmpeg from imageio-ffmpeg: pip install 'uavsense[video]'"
        ) from None
    try:
        return str(imageio_ffmpeg.get_ffmpeg_exe())
    except RuntimeError as exc:
        raise MissionError(f"MP4 export: no ffmpeg ({exc}); reinstall imageio-ffmpeg") from None


def _encoder(exe: str) -> list[str]:
    """libx264 where this ffmpeg has it (some builds leave it out), else mpeg4."""
    res = subprocess.run([exe, "-hide_banner", "-encoders"], capture_output=True, text=True)
    return ["libx264", "-crf", "18"] if " libx264 " in res.stdout else ["mpeg4", "-q:v", "2"]


def _write_mp4(
    frames: Iterator[np.ndarray], path: Path, size: tuple[int, int], fps: float, exe: str
) -> None:
    raw = f"-f rawvideo -pix_fmt rgb24 -s {size[0]}x{size[1]} -r {fps:g} -i -".split()
    cmd = [exe, "-hide_banner", "-loglevel", "error", *raw, "-an", "-c:v", *_encoder(exe)]
    cmd += ["-pix_fmt", "yuv420p", "-f", "mp4", "-y", str(path)]
    # stderr to a file, not a pipe: an unread pipe that fills would stall ffmpeg.
    with tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=err)
        assert proc.stdin is not None
        try:
            for rgb in frames:
                proc.stdin.write(rgb.tobytes())
        except BrokenPipeError:
            pass  # ffmpeg stopped: its exit code and stderr say why
        except BaseException:
            proc.kill()
            raise
        finally:
            with contextlib.suppress(BrokenPipeError):
                proc.stdin.close()
            code = proc.wait()  # also after a kill: no process left behind
        if code != 0:
            err.seek(0)
            tail = err.read().decode("utf-8", "replace").strip().splitlines()[-5:]
            raise MissionError(f"{path}: ffmpeg failed (exit {code}): {' | '.join(tail)}")


def _check(out: Path, fps: float, every: int, scale: int | None) -> None:
    if out.suffix.lower() not in FORMATS:
        raise MissionError(f"--export {out}: give a .gif or .mp4 file")
    if not (math.isfinite(fps) and fps > 0):
        raise MissionError(f"fps {fps}: give a positive number of frames a second")
    if every < 1:
        raise MissionError(f"every {every}: give a frame every 1 or more steps")
    if scale is not None and scale < 1:
        raise MissionError(f"scale {scale}: give 1 or more pixels a cell")


def _open(run_dir: Path) -> RunData:
    data = RunData(run_dir)
    if data.history is None:
        data.close()
        raise MissionError(
            f"{run_dir}: no belief_steps.bin (a run folder of an older uavsense); "
            "run the mission again to animate it"
        )
    if not data.steps:
        data.close()
        raise MissionError(f"{run_dir}: no step recorded yet; nothing to animate")
    return data


def export_animation(
    run_dir: Path,
    out: Path,
    *,
    fps: float = 10.0,
    every: int = 1,
    scale: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> AnimationInfo:
    """Write the run folder ``run_dir`` as an animation ``out`` (``.gif`` or ``.mp4``).

    Parameters
    ----------
    run_dir : Path
        A run folder with ``belief_steps.bin`` (docs/run-folder.md).
    out : Path
        Written whole or not at all; its folder is created.
    fps : float
        Frames a second.
    every : int
        One frame every ``every`` steps (steps 0, every, 2 every … and the last).
    scale : int, optional
        Pixels a cell side; default 1 for maps of 300 cells a side or more, else the
        least making a panel 300 pixels.
    progress : callable, optional
        ``progress(done, total)`` after each frame.

    Returns
    -------
    AnimationInfo

    Raises
    ------
    MissionError
        Another suffix, a bad value, no recording or no step, no ffmpeg (MP4), or
        ffmpeg failing.
    """
    _check(out, fps, every, scale)
    exe = _ffmpeg() if out.suffix.lower() == ".mp4" else ""
    data = _open(run_dir)
    try:
        assert data.history is not None
        s = scale or max(1, math.ceil(MIN_PANEL_PX / max(data.history.shape)))
        render = _Frames(data, s)
        last = data.steps_done
        steps = [*range(0, last + 1, every)] + ([] if last % every == 0 else [last])
        table = _colour_table()

        def frames() -> Iterator[np.ndarray]:
            for done, step in enumerate(steps, 1):
                yield render.ids(step)
                if progress is not None:
                    progress(done, len(steps))

        out.parent.mkdir(parents=True, exist_ok=True)
        with replacing(out) as tmp:
            if exe:
                rgb = (np.take(table, ids, axis=0) for ids in frames())
                _write_mp4(rgb, tmp, (render.width, render.height), fps, exe)
            else:
                _write_gif((_gif_frame(ids, table) for ids in frames()), tmp, fps)
    finally:
        data.close()
    return AnimationInfo(out, len(steps), render.width, render.height, fps, s, render.panels)
