"""The colours of a belief map: one RGB colour per recorded byte ``q = ⌊256 p⌋``.

Brown for bare ground (p = 0), white for "unknown" (p = 0.5), green for vegetation
(p = 1): matplotlib's diverging ``BrBG`` map, sampled at the 256 bytes. The page and
the animations colour cells with this same table, so a pixel's colour gives back the
recorded byte. Each UAV has a colour of its own, :data:`UAV_COLOURS`.
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = ["COLORMAP", "UAV_COLOURS", "colour", "lut"]

COLORMAP = "BrBG"
# One colour per UAV (UAV i takes i mod 8) for tracks, footprints and curves, on the
# page and in animations: away from the maps' browns, white and teals, and from the
# team's black curve.
UAV_COLOURS: tuple[tuple[int, int, int], ...] = (
    (214, 39, 40),
    (31, 119, 180),
    (255, 127, 14),
    (148, 103, 189),
    (240, 50, 230),
    (188, 189, 34),
    (127, 127, 127),
    (23, 23, 120),
)


@functools.cache
def _table() -> np.ndarray:
    from matplotlib import colormaps  # imported on first use: matplotlib is slow to load

    rgba = colormaps[COLORMAP]((np.arange(256) + 0.5) / 256.0)  # each level's middle
    table = np.rint(rgba[:, :3] * 255.0).astype(np.uint8)
    table.flags.writeable = False
    return table


def lut() -> np.ndarray:
    """The colour of each byte: uint8, shape (256, 3), read-only."""
    return _table()


def colour(q: np.ndarray) -> np.ndarray:
    """RGB image of recorded bytes ``q`` (uint8, shape (rows, cols)): shape (rows, cols, 3)."""
    return _table()[q]
