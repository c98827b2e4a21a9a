"""Virtual downward camera over a terrain raster (docs/method.md §2, sensor).

The camera turns a position in field metres, from any source (the lattice offline,
telemetry in flight, a log in replay), into the footprint cells and a noisy binary
observation of them.
"""

from __future__ import annotations

import numpy as np

from autonomy.lattice import Field
from autonomy.sensor import Observation, SensorModel

__all__ = ["VirtualCamera"]


class VirtualCamera:
    """Photographs the ground truth through the sensor model.

    Parameters
    ----------
    terrain : ndarray of uint8, shape (cells, cells)
        Ground truth, row 0 north.
    field : Field
    sensor : SensorModel
    """

    def __init__(self, terrain: np.ndarray, field: Field, sensor: SensorModel) -> None:
        terrain = np.asarray(terrain)
        if terrain.shape != (field.cells, field.cells):
            raise ValueError(
                f"terrain shape {terrain.shape} does not match the field "
                f"({field.cells} x {field.cells} cells)"
            )
        self.terrain = (terrain != 0).astype(np.uint8)
        self.field = field
        self.sensor = sensor

    def footprint(self, north_m: float, east_m: float, altitude_m: float) -> tuple[slice, slice]:
        return self.sensor.footprint(self.field, north_m, east_m, altitude_m)

    def observe(
        self, north_m: float, east_m: float, altitude_m: float, *, rng: np.random.Generator
    ) -> Observation:
        """One photo from ``(north_m, east_m, altitude_m)``: each cell flips with the
        false-positive / false-negative rate of that altitude."""
        rows, cols = self.footprint(north_m, east_m, altitude_m)
        truth = self.terrain[rows, cols]
        fp, fn = self.sensor.rates(altitude_m)
        u = rng.random(truth.shape)
        if fp == fn:
            z = truth ^ (u < fp)
        else:
            z = np.where(truth == 1, u >= fn, u < fp)
        return Observation(rows, cols, z.astype(np.uint8), north_m, east_m, altitude_m)
