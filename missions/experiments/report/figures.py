"""The report's figures: metric curves with spread bands, and the sensing curves.

Figures are made with :class:`matplotlib.figure.Figure` (Agg), never through pyplot;
each is saved as PNG (embedded in REPORT.md) and PDF (for a paper), whole or not at
all. A :class:`Painter` draws them in this process or on a pool of processes: their
text layout is most of a report's time, and it holds the GIL.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from missions import atomic

__all__ = ["YLABELS", "Painter", "plot_band_panels", "plot_sensing", "plot_tracks", "save"]

YLABELS = {
    "entropy": "entropy (nats)",
    "mse": "MSE",
    "coverage": "coverage",
    "altitude_m": "altitude (m)",
    "misalignment": "misalignment",
}


class Painter:
    """Draws figures: one after another here (``workers`` 1), or ``workers`` at a time
    in processes of their own (started at the first figure). Leaving the ``with`` block
    waits for every figure; the first that failed raises there.

    Parameters
    ----------
    workers : int
        Figures drawn at once.
    """

    def __init__(self, workers: int = 1) -> None:
        self.workers = max(int(workers), 1)
        self._pool: ProcessPoolExecutor | None = None
        self._drawing: list[Future[None]] = []

    def draw(self, plot: Callable[..., None], *args: Any, **kwargs: Any) -> None:
        """``plot(*args, **kwargs)``, now or on the pool (arguments must pickle)."""
        if self.workers == 1:
            plot(*args, **kwargs)
            return
        if self._pool is None:
            # The platform's way of starting processes, as the experiment's local
            # workers: spawning would run a caller's script again in each.
            self._pool = ProcessPoolExecutor(self.workers)
        self._drawing.append(self._pool.submit(plot, *args, **kwargs))

    def __enter__(self) -> Painter:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        if self._pool is None:
            return
        try:
            if kind is None:
                for future in self._drawing:
                    future.result()
        finally:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool, self._drawing = None, []


def save(fig: Figure, path: Path) -> None:
    """``path`` (.png) and the same figure beside it as .pdf."""
    for target in (path, path.with_suffix(".pdf")):
        with atomic.replacing(target) as tmp:
            fig.savefig(tmp, dpi=110)


def plot_band_panels(
    path: Path,
    panels: Sequence[tuple[str, str, dict[str, np.ndarray]]],
    *,
    columns: int = 2,
    title: str = "",
) -> None:
    """One subplot per panel ``(title, metric, {label: curves})``: each label's mean
    over runs as a line, mean ± sd as a band; ``curves`` has shape (runs, steps + 1).
    """
    rows = -(-len(panels) // columns)
    fig = Figure(figsize=(4.6 * columns, 3.2 * rows + (0.4 if title else 0.0)))
    axes = fig.subplots(rows, columns, squeeze=False).ravel()
    for ax, (name, metric, curves) in zip(axes, panels, strict=False):
        for label, runs in curves.items():
            mean = np.nanmean(runs, axis=0)
            sd = np.nanstd(runs, axis=0)
            steps = np.arange(mean.size)
            (line,) = ax.plot(steps, mean, lw=1.3, label=label)
            ax.fill_between(steps, mean - sd, mean + sd, color=line.get_color(), alpha=0.2, lw=0)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("step")
        ax.set_ylabel(YLABELS.get(metric, metric))
        ax.grid(alpha=0.3)
        if metric in ("entropy", "mse", "misalignment"):
            ax.set_yscale("log")
        ax.legend(fontsize=6.5)
    for ax in axes[len(panels) :]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save(fig, path)


def plot_sensing(
    path: Path,
    altitude_m: np.ndarray,
    error_rates: dict[str, np.ndarray],
    gains: dict[str, np.ndarray],
    best: dict[str, float],
) -> None:
    """Fig. 1: left, error rate against altitude per ``b``; right, a photo's gain on a
    uniform prior against altitude per configuration, its best altitude marked."""
    fig = Figure(figsize=(10, 3.8))
    left, right = fig.subplots(1, 2)
    for label, rate in error_rates.items():
        left.plot(altitude_m, rate, label=label, lw=1.3)
    left.set_xlabel("altitude (m)")
    left.set_ylabel("error rate σ(h)")
    left.grid(alpha=0.3)
    left.legend(fontsize=7)
    for label, gain in gains.items():
        (line,) = right.plot(altitude_m, gain, label=label, lw=1.2)
        h = best[label]
        right.plot([h], [np.interp(h, altitude_m, gain)], "o", color=line.get_color(), ms=4)
    right.set_xlabel("altitude (m)")
    right.set_ylabel("information gain of a photo (nats)")
    right.grid(alpha=0.3)
    right.legend(fontsize=6)
    fig.tight_layout()
    save(fig, path)


def plot_tracks(
    path: Path, runs: Sequence[tuple[str, Sequence[np.ndarray]]], size_m: float
) -> None:
    """One 3-D subplot per run ``(title, tracks)``; each track (one per UAV) has shape
    (steps + 1, 3): north, east, altitude (m)."""
    fig = Figure(figsize=(4.4 * len(runs), 4.2))
    for i, (title, tracks) in enumerate(runs):
        ax = fig.add_subplot(1, len(runs), i + 1, projection="3d")
        for uav, track in enumerate(tracks):
            ax.plot(track[:, 1], track[:, 0], track[:, 2], lw=0.8, label=f"UAV {uav}")
            ax.scatter(track[:1, 1], track[:1, 0], track[:1, 2], marker="o", s=14)
        ax.set_xlim(0, size_m)
        ax.set_ylim(0, size_m)
        ax.set_zlim(bottom=0)
        ax.set_xlabel("east (m)", fontsize=7)
        ax.set_ylabel("north (m)", fontsize=7)
        ax.set_zlabel("altitude (m)", fontsize=7)
        ax.set_title(title, fontsize=8)
        if len(tracks) > 1:
            ax.legend(fontsize=6)
    fig.tight_layout()
    save(fig, path)
