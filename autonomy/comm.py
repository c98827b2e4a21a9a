"""Who can talk to whom: the communication graph of a team (docs/method.md §5).

Two UAVs are neighbours when within range ``R``. The default metric is the 3-D
Euclidean distance in metres (the paper's words); the reference simulator used a box
of ``R`` lattice steps per axis instead (``|Δnorth|, |Δeast| ≤ R·Δh``,
``|Δalt| ≤ R·Δv``). Both are available, by name.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from autonomy.lattice import Lattice
from autonomy.params import check_settings, setting

__all__ = ["COMM_METRICS", "CommGraph"]

COMM_METRICS = ("euclidean", "lattice-box")
# Distances equal to the range, up to float noise, are in range.
_RANGE_TOL = 1e-9


@dataclass(frozen=True)
class CommGraph:
    """Who can talk to whom, from the UAVs' positions.

    Parameters
    ----------
    lattice : Lattice
    metric : {"euclidean", "lattice-box"}
        ``"euclidean"``: 3-D distance ≤ ``range_m``. ``"lattice-box"`` (the reference
        simulator): ``|Δnorth|, |Δeast| ≤ range_steps·Δh`` and ``|Δalt| ≤ range_steps·Δv``.
    range_m : float
    range_steps : float
    """

    lattice: Lattice
    metric: str = setting(
        "euclidean", kind=str, choices=COMM_METRICS, help="who counts as a neighbour"
    )
    range_m: float = setting(25.0, kind=float, lo=0.0, help="Euclidean range, metres")
    range_steps: float = setting(
        5.0, kind=float, lo=0.0, help="lattice-box range, lattice steps per axis"
    )

    def __post_init__(self) -> None:
        check_settings(self)

    def in_range(self, a: tuple[float, float, float], b: tuple[float, float, float]) -> bool:
        """Whether two positions ``(north_m, east_m, altitude_m)`` are neighbours."""
        d = [abs(x - y) for x, y in zip(a, b, strict=True)]
        if self.metric == "euclidean":
            return math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2) <= self.range_m + _RANGE_TOL
        h = self.range_steps * self.lattice.spacing_m + _RANGE_TOL
        v = self.range_steps * self.lattice.level_spacing_m + _RANGE_TOL
        return d[0] <= h and d[1] <= h and d[2] <= v

    def adjacency(self, positions: Sequence[tuple[float, float, float]]) -> np.ndarray:
        """Symmetric boolean matrix of neighbours (no self-loops), shape ``(n, n)``."""
        n = len(positions)
        adj = np.zeros((n, n), dtype=bool)
        for i in range(n):
            for j in range(i + 1, n):
                adj[i, j] = adj[j, i] = self.in_range(positions[i], positions[j])
        return adj
