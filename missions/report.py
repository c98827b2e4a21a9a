"""Plots of a run: maps, metric curves, the 3-D trajectory (PNG).

The only module that plots; the numeric packages never do. Figures are made with
:class:`matplotlib.figure.Figure` directly (rendered by Agg), not through pyplot, so
plotting changes no global state: no backend is chosen for the process and no figure
is left open.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from missions import atomic

__all__ = ["plot_curves", "plot_map", "plot_maps", "plot_trajectory3d"]

_CURVES = (
    ("entropy", "entropy (nats)"),
    ("mse", "MSE"),
    ("altitude_m", "altitude (m)"),
    ("coverage", "coverage"),
)


def _save(fig: Figure, path: Path) -> None:
    """Save ``fig`` to ``path`` whole (written beside it, then renamed)."""
    with atomic.replacing(path) as tmp:
        fig.savefig(tmp, dpi=110)


def plot_map(
    path: Path,
    raster: np.ndarray,
    *,
    title: str,
    size_m: float,
    cmap: str = "viridis",
    vmin: float = 0.0,
    vmax: float = 1.0,
) -> None:
    """One raster, north up, axes in field metres."""
    plot_maps(path, [raster], titles=[title], size_m=size_m, cmap=cmap, vmin=vmin, vmax=vmax)


def plot_maps(
    path: Path,
    rasters: list[np.ndarray],
    *,
    titles: list[str],
    size_m: float,
    cmap: str = "viridis",
    vmin: float = 0.0,
    vmax: float = 1.0,
) -> None:
    n = len(rasters)
    fig = Figure(figsize=(4.2 * n + 0.8, 4.2))
    axes = fig.subplots(1, n, squeeze=False)
    for ax, raster, title in zip(axes[0], rasters, titles, strict=True):
        im = ax.imshow(
            raster,
            origin="upper",
            extent=(0, size_m, 0, size_m),
            cmap=cmap,
            vmin=vmin,
            vmax=vmax,
            interpolation="nearest",
        )
        ax.set_title(title)
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.85)
    _save(fig, path)


def plot_curves(
    out_dir: Path, steps: np.ndarray, series: dict[str, np.ndarray], labels: list[str]
) -> None:
    """``entropy.png``, ``mse.png``, ``altitude.png``, ``coverage.png``.

    ``series[name]`` has shape ``(len(steps), len(labels))``: one column per curve.
    """
    for name, ylabel in _CURVES:
        fig = Figure(figsize=(6, 3.6))
        ax = fig.subplots()
        values = series[name]
        for j, label in enumerate(labels):
            ax.plot(steps, values[:, j], label=label, lw=1.4)
        ax.set_xlabel("step")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if len(labels) > 1:
            ax.legend(fontsize=8)
        fig.tight_layout()
        _save(fig, out_dir / f"{'altitude' if name == 'altitude_m' else name}.png")


def plot_trajectory3d(
    path: Path, tracks: list[np.ndarray], labels: list[str], size_m: float
) -> None:
    """UAV tracks in the field frame; each track has shape ``(steps, 3)``: north, east, up."""
    fig = Figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    for track, label in zip(tracks, labels, strict=True):
        ax.plot(track[:, 1], track[:, 0], track[:, 2], lw=1.0, label=label)
        ax.scatter(track[:1, 1], track[:1, 0], track[:1, 2], marker="o", s=20)
    ax.set_xlim(0, size_m)
    ax.set_ylim(0, size_m)
    ax.set_zlim(bottom=0)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_zlabel("altitude (m)")
    if len(labels) > 1:
        ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)
