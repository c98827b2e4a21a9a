"""Altitude-dependent binary sensor and its footprint (SPEC.md §2).

Per cell of the footprint the sensor reports ``z = m`` with probability ``1 − σ(h)``
and the flipped value otherwise, independently across cells, with
``σ(h) = min(a (1 − e^(−b h)), 0.5)``. A per-level table of symmetric error rates,
or separate false-positive / false-negative tables, replace the formula when given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autonomy.lattice import Field

__all__ = ["Observation", "SensorModel", "binary_index"]

_MIN_RATE = 1e-9


def _check_rates(name: str, rates: tuple[float, ...] | None, levels: int | None) -> None:
    if rates is None:
        return
    if levels is not None and len(rates) != levels:
        raise ValueError(f"{name} must list one rate per level ({levels}), got {len(rates)}")
    for r in rates:
        if not (isinstance(r, int | float) and 0.0 < r <= 0.5):
            raise ValueError(f"{name} entries must be in (0, 0.5], got {r!r}")


def binary_index(z: np.ndarray) -> np.ndarray:
    """A binary observation as 0/1 indices for lookup tables (no copy for bool or
    uint8; a lookup with ``mode="clip"`` maps any nonzero uint8 to 1)."""
    z = np.asarray(z)
    if z.dtype == np.bool_:
        return z.view(np.uint8)
    return z if z.dtype == np.uint8 else (z != 0).view(np.uint8)


@dataclass(frozen=True)
class SensorModel:
    """Footprint geometry and error rates of the downward camera.

    Parameters
    ----------
    fov_deg : float
        Full field of view of the square footprint, degrees.
    a, b : float
        Parameters of ``σ(h) = a (1 − e^(−b h))`` (capped at 0.5).
    level_altitudes_m : tuple of float, optional
        Altitudes the rate tables refer to (one per lattice level). Required with a
        table; an altitude between levels uses the nearest level's rate.
    error_rates : tuple of float, optional
        Symmetric error rate per level, instead of the formula.
    false_positive_rates, false_negative_rates : tuple of float, optional
        Asymmetric rates per level: ``p(z=1 | m=0)`` and ``p(z=0 | m=1)``. Both or
        neither; they exclude ``error_rates``.
    """

    fov_deg: float = 30.0
    a: float = 1.0
    b: float = 0.015
    level_altitudes_m: tuple[float, ...] | None = None
    error_rates: tuple[float, ...] | None = None
    false_positive_rates: tuple[float, ...] | None = None
    false_negative_rates: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.fov_deg, int | float) and 0.0 < self.fov_deg < 180.0):
            raise ValueError(f"fov_deg must be in (0, 180) degrees, got {self.fov_deg!r}")
        if not (self.a > 0 and self.b > 0):
            raise ValueError(f"a and b must be positive, got a={self.a!r}, b={self.b!r}")
        fp, fn = self.false_positive_rates, self.false_negative_rates
        if (fp is None) != (fn is None):
            raise ValueError("false_positive_rates and false_negative_rates go together")
        if fp is not None and self.error_rates is not None:
            raise ValueError("give error_rates or the false_positive/negative tables, not both")
        has_table = fp is not None or self.error_rates is not None
        if has_table and self.level_altitudes_m is None:
            raise ValueError("a rate table needs level_altitudes_m (one altitude per level)")
        levels = None if self.level_altitudes_m is None else len(self.level_altitudes_m)
        _check_rates("error_rates", self.error_rates, levels)
        _check_rates("false_positive_rates", fp, levels)
        _check_rates("false_negative_rates", fn, levels)

    @property
    def symmetric(self) -> bool:
        return self.false_positive_rates is None

    def _level_index(self, altitude_m: float) -> int:
        alts = np.asarray(self.level_altitudes_m)
        return int(np.argmin(np.abs(alts - altitude_m)))

    def rates(self, altitude_m: float) -> tuple[float, float]:
        """``(false_positive, false_negative)`` error rates at an altitude."""
        if self.false_positive_rates is not None:
            i = self._level_index(altitude_m)
            return float(self.false_positive_rates[i]), float(self.false_negative_rates[i])
        if self.error_rates is not None:
            s = float(self.error_rates[self._level_index(altitude_m)])
            return s, s
        s = min(self.a * (1.0 - math.exp(-self.b * max(altitude_m, 0.0))), 0.5)
        # A perfect sensor (h = 0) would make the log-likelihoods infinite.
        s = max(s, _MIN_RATE)
        return s, s

    def error_rate(self, altitude_m: float) -> float:
        """Symmetric ``σ(h)``; for an asymmetric model, the mean of the two rates."""
        fp, fn = self.rates(altitude_m)
        return 0.5 * (fp + fn)

    def footprint_side_m(self, altitude_m: float) -> float:
        """Side ``d(h) = 2 h tan(FoV / 2)`` of the square footprint, metres."""
        return 2.0 * altitude_m * math.tan(math.radians(self.fov_deg) / 2.0)

    def footprint(
        self, field: Field, north_m: float, east_m: float, altitude_m: float
    ) -> tuple[slice, slice]:
        """Raster cells ``C(x)`` of the footprint centred under the UAV, clipped.

        Returns
        -------
        rows, cols : slice
            Index ranges into the ``(cells, cells)`` raster.
        """
        half = 0.5 * self.footprint_side_m(altitude_m)
        return field.rows_cols_inside(north_m - half, north_m + half, east_m - half, east_m + half)

    def log_likelihood_ratio(self, z: np.ndarray, altitude_m: float) -> np.ndarray:
        """``log p(z | m=1) − log p(z | m=0)`` per cell, same shape as ``z``."""
        fp, fn = self.rates(altitude_m)
        lut = np.array([math.log(fn / (1.0 - fp)), math.log((1.0 - fn) / fp)])
        return lut.take(binary_index(z), mode="clip")


@dataclass(frozen=True, eq=False)
class Observation:
    """One photo: where it was taken and the binary cells it saw.

    Attributes
    ----------
    rows, cols : slice
        Footprint cells in the field raster.
    z : ndarray of uint8, shape (rows, cols)
        Noisy binary observation of those cells.
    north_m, east_m, altitude_m : float
        Camera position the photo was taken from (measured, in flight).
    """

    rows: slice
    cols: slice
    z: np.ndarray
    north_m: float
    east_m: float
    altitude_m: float
