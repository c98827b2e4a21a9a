"""Altitude-dependent binary sensor and its footprint (docs/method.md §2).

Per cell of the footprint the sensor reports ``z = m`` with probability ``1 − σ(h)``
and the flipped value otherwise, independently across cells, with
``σ(h) = min(a (1 − e^(−b h)), 0.5)``. A per-level table of symmetric error rates,
or separate false-positive / false-negative tables, replace the formula when given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from autonomy.lattice import Field
from autonomy.params import InvalidSetting, check_settings, setting

__all__ = ["Observation", "SensorModel", "binary_index"]

_MIN_RATE = 1e-9
# Every entry of a rate table: an error rate in (0, 0.5].
_RATES: dict[str, Any] = {"kind": "floats", "lo": 0.0, "hi": 0.5, "lo_open": True, "optional": True}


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

    fov_deg: float = setting(
        30.0,
        kind=float,
        lo=0.0,
        hi=180.0,
        lo_open=True,
        hi_open=True,
        help="full field of view of the square footprint, degrees",
    )
    a: float = setting(1.0, kind=float, lo=0.0, lo_open=True, help="a of σ(h) = a(1 − e^(−bh))")
    b: float = setting(
        0.015, kind=float, lo=0.0, lo_open=True, help="b of σ(h) = a(1 − e^(−bh)), 1/m"
    )
    level_altitudes_m: tuple[float, ...] | None = None
    error_rates: tuple[float, ...] | None = setting(
        None, help="symmetric error rate per level", **_RATES
    )
    false_positive_rates: tuple[float, ...] | None = setting(
        None, help="p(z=1 | m=0) per level (with false_negative_rates)", **_RATES
    )
    false_negative_rates: tuple[float, ...] | None = setting(
        None, help="p(z=0 | m=1) per level (with false_positive_rates)", **_RATES
    )

    def __post_init__(self) -> None:
        check_settings(self)
        fp, fn = self.false_positive_rates, self.false_negative_rates
        if (fp is None) != (fn is None):
            raise InvalidSetting(
                "false_positive_rates" if fn is None else "false_negative_rates",
                fp if fn is None else fn,
                "give false_positive_rates and false_negative_rates together",
            )
        if fp is not None and self.error_rates is not None:
            raise InvalidSetting(
                "error_rates",
                self.error_rates,
                "give it or the false_positive/negative tables, not both",
            )
        tables = {
            "error_rates": self.error_rates,
            "false_positive_rates": fp,
            "false_negative_rates": fn,
        }
        for name, rates in tables.items():
            if rates is None:
                continue
            if self.level_altitudes_m is None:
                raise InvalidSetting(name, rates, "a rate table needs level_altitudes_m")
            if len(rates) != len(self.level_altitudes_m):
                levels = len(self.level_altitudes_m)
                raise InvalidSetting(name, rates, f"needs one rate per lattice level ({levels})")

    @property
    def symmetric(self) -> bool:
        return self.false_positive_rates is None

    def _level_index(self, altitude_m: float) -> int:
        alts = np.asarray(self.level_altitudes_m)
        return int(np.argmin(np.abs(alts - altitude_m)))

    def rates(self, altitude_m: float) -> tuple[float, float]:
        """``(false_positive, false_negative)`` error rates at an altitude."""
        fp, fn = self.false_positive_rates, self.false_negative_rates
        if fp is not None and fn is not None:
            i = self._level_index(altitude_m)
            return float(fp[i]), float(fn[i])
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
