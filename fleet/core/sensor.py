"""The sensor model: the field read at the vehicles' positions, with optional seeded noise."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fleet.core.fields import Field, FieldError


@dataclass
class Sensor:
    """The field read at positions, plus optional seeded Gaussian noise (same units as sigma)."""

    field: Field
    noise_std: float = 0.0
    seed: int | None = None

    def __post_init__(self) -> None:
        if self.noise_std < 0:
            raise FieldError(f"sensor noise_std must be >= 0, got {self.noise_std}")
        self._rng = np.random.default_rng(self.seed)

    def read(self, points, altitudes=None) -> np.ndarray:
        """Readings at `points` (..., 2) metres ENU, at `altitudes` (...) m above home where
        the field varies with height (a plume, fleet.core.plume); returns (...)."""
        if altitudes is not None and getattr(self.field, "reads_altitude", False):
            values = self.field.value(points, altitudes)
        else:
            values = self.field.value(points)
        if self.noise_std > 0:
            values = values + self._rng.normal(0.0, self.noise_std, np.shape(values))
        return values
