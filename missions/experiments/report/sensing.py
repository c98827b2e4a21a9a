"""Fig. 1 of the paper from the sensor model alone: the error rate against altitude,
and the information gain of one photo on a uniform prior against altitude."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from autonomy.planners import information_gain
from autonomy.sensor import SensorModel
from missions.config import MissionError

__all__ = ["SensingCurves", "sensing_curves"]


@dataclass(frozen=True)
class SensingCurves:
    """Curves over ``altitude_m`` (shape (k,)); dict values have the same shape.

    Attributes
    ----------
    altitude_m : ndarray
    error_rates : dict
        ``"b=0.015"`` → σ(h).
    gains : dict
        ``"FoV 30°, b=0.015"`` → the photo's expected gain (nats): the cells of its
        footprint (clipped to the field) × the gain of one cell at P = 0.5.
    best_altitude_m : dict
        Same keys: the altitude of the largest gain.
    """

    altitude_m: np.ndarray
    error_rates: dict[str, np.ndarray]
    gains: dict[str, np.ndarray]
    best_altitude_m: dict[str, float]


def _list(settings: dict[str, Any], key: str, default: list[float]) -> list[float]:
    value = settings.get(key, default)
    values = value if isinstance(value, list) else [value]
    if not values or not all(isinstance(v, int | float) and v > 0 for v in values):
        raise MissionError(f"[sensing] {key} = {value!r}: give positive numbers")
    return [float(v) for v in values]


def sensing_curves(settings: dict[str, Any]) -> SensingCurves:
    """The curves for ``[sensing]`` settings: ``a``, ``b`` (list), ``fov_deg`` (list),
    ``max_altitude_m``, ``field_cells``, ``field_size_m``."""
    a = _list(settings, "a", [1.0])[0]
    bs = _list(settings, "b", [0.015])
    fovs = _list(settings, "fov_deg", [30.0])
    h_max = _list(settings, "max_altitude_m", [60.0])[0]
    cells = _list(settings, "field_cells", [400])[0]
    cell_m = _list(settings, "field_size_m", [50.0])[0] / cells
    h = np.linspace(0.5, h_max, 240)
    rates: dict[str, np.ndarray] = {}
    gains: dict[str, np.ndarray] = {}
    best: dict[str, float] = {}
    for b in bs:
        rate = np.array([SensorModel(a=a, b=b).error_rate(x) for x in h])
        rates[f"b={b:g}"] = rate
        per_cell = np.array(
            [float(information_gain(0.5, false_positive=r, false_negative=r)) for r in rate]
        )
        for fov in fovs:
            sensor = SensorModel(fov_deg=fov, a=a, b=b)
            side = np.minimum([sensor.footprint_side_m(x) for x in h], cells * cell_m)
            gain = per_cell * (side / cell_m) ** 2
            key = f"FoV {fov:g}°, b={b:g}"
            gains[key] = gain
            best[key] = float(h[int(np.argmax(gain))])
    return SensingCurves(h, rates, gains, best)
