"""Ground-truth terrain rasters: synthetic random fields and real imagery (docs/method.md §1).

Rasters are ``(row, col)`` with row 0 at the field's north edge, dtype uint8, values
0 (no vegetation) and 1 (vegetation).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

__all__ = [
    "ImageTerrainOptions",
    "excess_green",
    "load_mask",
    "read_image",
    "save_mask",
    "synthetic_terrain",
    "terrain_from_image",
]

# GeoTIFF ModelPixelScaleTag: (scale_x, scale_y, scale_z) in CRS units per pixel.
_MODEL_PIXEL_SCALE_TAG = 33550


def synthetic_terrain(
    cells: int, cluster_radius: float, *, rng: np.random.Generator | int | None = None
) -> np.ndarray:
    """Binary correlated Gaussian random field.

    White noise is filtered in the frequency domain by ``A(k) = |k|^(−r/2)`` (``A(0) =
    0``, ``k`` the integer FFT frequency indices), min–max normalised to [0, 1] and
    thresholded at 0.5. ``r = 0`` is white noise; larger ``r`` gives larger clusters.

    Parameters
    ----------
    cells : int
        Side of the square raster.
    cluster_radius : float
        ``r`` ≥ 0.
    rng : Generator, int or None

    Returns
    -------
    ndarray of uint8, shape (cells, cells)
    """
    if not (isinstance(cells, int) and cells >= 2):
        raise ValueError(f"cells must be an integer >= 2, got {cells!r}")
    if not cluster_radius >= 0:
        raise ValueError(f"cluster_radius must be >= 0, got {cluster_radius!r}")
    rng = np.random.default_rng(rng)
    noise = rng.standard_normal((cells, cells))
    k = np.fft.fftfreq(cells) * cells
    kk = np.hypot(k[:, None], k[None, :])
    amplitude = np.zeros_like(kk)
    nz = kk > 0
    amplitude[nz] = kk[nz] ** (-cluster_radius / 2.0)
    field = np.real(np.fft.ifft2(np.fft.fft2(noise) * amplitude))
    lo, hi = field.min(), field.max()
    field = (field - lo) / (hi - lo) if hi > lo else np.zeros_like(field)
    return (field > 0.5).astype(np.uint8)


def read_image(path: str | Path) -> tuple[np.ndarray, float | None]:
    """Read an RGB image and, for a GeoTIFF, its ground sampling distance.

    Returns
    -------
    rgb : ndarray of uint8, shape (rows, cols, 3)
    gsd_m : float or None
        Metres per pixel from the GeoTIFF pixel scale (assumes a metric CRS), else None.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"image file not found: {path}")
    try:
        with Image.open(path) as im:
            gsd = None
            tags = getattr(im, "tag_v2", None)
            if tags is not None and _MODEL_PIXEL_SCALE_TAG in tags:
                sx, sy = tags[_MODEL_PIXEL_SCALE_TAG][:2]
                if sx > 0 and abs(sx - sy) <= 1e-6 * sx:
                    gsd = float(sx)
            rgb = np.asarray(im.convert("RGB"))
    except OSError as exc:
        raise ValueError(f"cannot read image {path}: {exc}") from None
    return rgb, gsd


def excess_green(rgb: np.ndarray) -> np.ndarray:
    """Excess Green ``2g − r − b`` on chromatic coordinates; 0 where R+G+B = 0.

    Parameters
    ----------
    rgb : ndarray, shape (rows, cols, 3)

    Returns
    -------
    ndarray of float64, shape (rows, cols)
    """
    x = np.asarray(rgb, dtype=np.float64)
    s = x.sum(axis=2)
    safe = np.where(s > 0, s, 1.0)
    r, g, b = (x[..., i] / safe for i in range(3))
    return np.where(s > 0, 2.0 * g - r - b, 0.0)


@dataclass(frozen=True)
class ImageTerrainOptions:
    """Settings of the imagery → binary pipeline.

    Parameters
    ----------
    field_size_m : float
        Side of the square to crop, metres (needs ``gsd_m``; else the largest square).
    gsd_m : float, optional
        Ground sampling distance, metres per pixel.
    background_threshold : int
        Pixels whose grayscale value is at most this are no-data (black background).
    exg_threshold : float
        Vegetation where ExG exceeds it.
    smoothing_sigma_cells : float
        Gaussian smoothing of the binary map (0 disables it).
    """

    field_size_m: float = 50.0
    gsd_m: float | None = None
    background_threshold: int = 8
    exg_threshold: float = 0.08
    smoothing_sigma_cells: float = 1.0


def _valid_square(valid: np.ndarray, side_px: int | None) -> tuple[slice, slice]:
    rows = np.flatnonzero(valid.any(axis=1))
    cols = np.flatnonzero(valid.any(axis=0))
    if rows.size == 0:
        raise ValueError("the image is all background (no pixel above the threshold)")
    r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    side = min(r1 - r0, c1 - c0) if side_px is None else min(side_px, r1 - r0, c1 - c0)
    rs = r0 + (r1 - r0 - side) // 2
    cs = c0 + (c1 - c0 - side) // 2
    return slice(rs, rs + side), slice(cs, cs + side)


def terrain_from_image(
    rgb: np.ndarray, cells: int, options: ImageTerrainOptions | None = None
) -> np.ndarray:
    """Binary vegetation map of an RGB orthophoto (docs/method.md §1, real terrain).

    Background removal, square crop of the valid region (about ``field_size_m``
    metres when the ground sampling distance is known), resize to ``cells × cells``,
    ExG > threshold, Gaussian smoothing, threshold at 0.5.

    Parameters
    ----------
    rgb : ndarray of uint8, shape (rows, cols, 3)
    cells : int
    options : ImageTerrainOptions, optional

    Returns
    -------
    ndarray of uint8, shape (cells, cells)
    """
    opts = options or ImageTerrainOptions()
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"expected an RGB image of shape (rows, cols, 3), got {rgb.shape}")
    gray = cv2.cvtColor(np.ascontiguousarray(rgb, dtype=np.uint8), cv2.COLOR_RGB2GRAY)
    valid = gray > opts.background_threshold
    side_px = None if opts.gsd_m is None else max(1, round(opts.field_size_m / opts.gsd_m))
    rows, cols = _valid_square(valid, side_px)
    crop = np.where(valid[rows, cols, None], rgb[rows, cols], 0).astype(np.uint8)
    resized = cv2.resize(crop, (cells, cells), interpolation=cv2.INTER_AREA)
    binary: np.ndarray = (excess_green(resized) > opts.exg_threshold).astype(np.float64)
    if opts.smoothing_sigma_cells > 0:
        binary = cv2.GaussianBlur(
            binary, (0, 0), sigmaX=opts.smoothing_sigma_cells, borderType=cv2.BORDER_REFLECT
        )
    return (binary > 0.5).astype(np.uint8)


def load_mask(path: str | Path) -> np.ndarray:
    """Read a binary mask from ``.npy`` or an image (nonzero = vegetation)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"mask file not found: {path}")
    if path.suffix.lower() == ".npy":
        arr = np.load(path, allow_pickle=False)
    else:
        with Image.open(path) as im:
            arr = np.asarray(im.convert("L"))
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise ValueError(f"mask {path} must be a square 2-D array, got shape {arr.shape}")
    return (arr != 0).astype(np.uint8)


def save_mask(path: str | Path, mask: np.ndarray) -> None:
    """Write a binary mask as ``.npy`` or as a black/white PNG (by suffix)."""
    path = Path(path)
    m = (np.asarray(mask) != 0).astype(np.uint8)
    if path.suffix.lower() == ".npy":
        np.save(path, m)
    else:
        Image.fromarray(m * 255).save(path)
