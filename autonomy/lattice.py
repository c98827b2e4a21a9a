"""Field raster, configuration lattice, poses and actions (docs/method.md §1–2).

The field is a square of ``size_m`` metres split into ``cells × cells`` raster cells;
raster row 0 is the field's north edge. The local frame is NED with its origin at
the south-west corner: ``north_m`` grows with decreasing row, ``east_m`` with column.
:meth:`Field.rows_cols_inside` is the one place that turns metres into raster
indices.

The lattice is ``horizontal × horizontal`` waypoints spaced edge to edge over the
field, with ``levels`` altitudes spaced ``Δv = Δh / tan(level_angle_deg)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from autonomy.params import check_settings, setting

__all__ = ["ACTIONS", "Action", "Field", "Lattice", "Pose"]

# Tolerance (in cells) for a cell centre lying exactly on a footprint edge: float
# noise must not decide whether an edge row is in or out.
_EDGE_TOL_CELLS = 1e-9


@dataclass(frozen=True)
class Field:
    """A square field of ``size_m`` metres rasterised into ``cells × cells``."""

    size_m: float = setting(50.0, kind=float, lo=0.0, lo_open=True, help="side of the field")
    cells: int = setting(400, kind=int, lo=2, hi=20000, help="raster cells per side")

    def __post_init__(self) -> None:
        check_settings(self)

    @property
    def cell_m(self) -> float:
        """Side of one raster cell in metres."""
        return self.size_m / self.cells

    def rows_cols_inside(
        self, north_lo_m: float, north_hi_m: float, east_lo_m: float, east_hi_m: float
    ) -> tuple[slice, slice]:
        """Raster cells whose centres fall inside a closed north/east box, clipped.

        Returns
        -------
        rows, cols : slice
            Slices into a ``(cells, cells)`` raster; empty slices when the box misses
            the field.
        """
        c = self.cell_m
        n = self.cells
        # Cell (row, col) has its centre at north = size - (row + .5) c, east = (col + .5) c.
        row_lo = math.ceil((self.size_m - north_hi_m) / c - 0.5 - _EDGE_TOL_CELLS)
        row_hi = math.floor((self.size_m - north_lo_m) / c - 0.5 + _EDGE_TOL_CELLS)
        col_lo = math.ceil(east_lo_m / c - 0.5 - _EDGE_TOL_CELLS)
        col_hi = math.floor(east_hi_m / c - 0.5 + _EDGE_TOL_CELLS)
        r0, r1 = max(row_lo, 0), min(row_hi, n - 1) + 1
        c0, c1 = max(col_lo, 0), min(col_hi, n - 1) + 1
        return slice(r0, max(r0, r1)), slice(c0, max(c0, c1))

    def cell_centres_m(self) -> tuple[np.ndarray, np.ndarray]:
        """North and east coordinates of the cell centres.

        Returns
        -------
        north_m : ndarray, shape (cells,)
            North coordinate of each raster row (decreasing with the row index).
        east_m : ndarray, shape (cells,)
            East coordinate of each raster column.
        """
        idx = np.arange(self.cells) + 0.5
        return self.size_m - idx * self.cell_m, idx * self.cell_m


class Action(Enum):
    """One lattice step. ``front`` is +north, ``right`` is +east, ``up`` is +altitude."""

    UP = (0, 0, 1)
    DOWN = (0, 0, -1)
    FRONT = (1, 0, 0)
    BACK = (-1, 0, 0)
    LEFT = (0, -1, 0)
    RIGHT = (0, 1, 0)
    HOVER = (0, 0, 0)

    # Actions key the planner's dicts several times a candidate: Enum's own hash (of
    # the name) and ``value`` run in Python, identity hashing and a plain attribute
    # do not. Nothing depends on the hash's value (no set of actions is iterated).
    __hash__ = object.__hash__

    def __init__(self, north: int, east: int, level: int) -> None:
        self.delta: tuple[int, int, int] = (north, east, level)
        """The step in (north index, east index, level)."""


ACTIONS: tuple[Action, ...] = tuple(Action)


@dataclass(frozen=True, order=True)
class Pose:
    """A lattice pose: north index, east index, altitude level (all from 0)."""

    north: int
    east: int
    level: int

    def moved(self, action: Action) -> Pose:
        dn, de, dl = action.delta
        return Pose(self.north + dn, self.east + de, self.level + dl)


@dataclass(frozen=True)
class Lattice:
    """The configuration lattice over a field (docs/method.md §2).

    Parameters
    ----------
    field : Field
        The field the lattice spans edge to edge.
    horizontal : int
        Waypoints per horizontal axis (17).
    levels : int
        Altitude levels (6).
    level_angle_deg : float
        ``Δv = Δh / tan(level_angle_deg)``; 30° gives the paper's 5.41 m spacing.
    """

    field: Field = Field()
    horizontal: int = setting(
        17, kind=int, lo=2, hi=1000, help="waypoints per horizontal axis, edge to edge"
    )
    levels: int = setting(6, kind=int, lo=1, hi=100, help="altitude levels")
    level_angle_deg: float = setting(
        30.0,
        kind=float,
        lo=0.0,
        hi=90.0,
        lo_open=True,
        hi_open=True,
        help="level spacing Δv = Δh / tan(angle)",
    )

    def __post_init__(self) -> None:
        check_settings(self)

    @property
    def spacing_m(self) -> float:
        """Horizontal spacing ``Δh`` in metres."""
        return self.field.size_m / (self.horizontal - 1)

    @property
    def level_spacing_m(self) -> float:
        """Vertical spacing ``Δv`` in metres."""
        return self.spacing_m / math.tan(math.radians(self.level_angle_deg))

    def altitude_m(self, level: int) -> float:
        """Altitude above ground of a level (level 0 is ``Δv``, not the ground)."""
        return (level + 1) * self.level_spacing_m

    def altitudes_m(self) -> np.ndarray:
        """Altitudes of all levels, shape ``(levels,)``."""
        return (np.arange(self.levels) + 1) * self.level_spacing_m

    def contains(self, pose: Pose) -> bool:
        h = self.horizontal
        return 0 <= pose.north < h and 0 <= pose.east < h and 0 <= pose.level < self.levels

    def admissible(self, pose: Pose) -> tuple[Action, ...]:
        """Actions that keep the UAV on the lattice, in :data:`ACTIONS` order."""
        return tuple(a for a in ACTIONS if self.contains(pose.moved(a)))

    def to_metres(self, pose: Pose) -> tuple[float, float, float]:
        """``(north_m, east_m, altitude_m)`` of a lattice pose in the field frame."""
        return (
            pose.north * self.spacing_m,
            pose.east * self.spacing_m,
            self.altitude_m(pose.level),
        )

    def nearest_pose(self, north_m: float, east_m: float, altitude_m: float) -> Pose:
        """The lattice pose nearest to a position in metres (clamped to the lattice)."""
        h = self.horizontal - 1

        def clamp(v: float, hi: int) -> int:
            return int(min(max(round(v), 0), hi))

        return Pose(
            clamp(north_m / self.spacing_m, h),
            clamp(east_m / self.spacing_m, h),
            clamp(altitude_m / self.level_spacing_m - 1.0, self.levels - 1),
        )
