"""What every field model shares: the error a field raises, and its points' checks.

Split from fleet.core.fields so that a model in a module of its own (fleet.core.plume) and
fleet.core.fields, which describes every model, need not import each other.
"""

from __future__ import annotations

import math

from fleet.errors import FleetError


class FieldError(FleetError):
    """A field specification or query that cannot be honoured."""


def as_pair(value, what: str = "centre") -> tuple[float, float]:
    """`value` as two finite floats (east, north) metres; FieldError naming `what` otherwise."""
    try:
        x, y = (float(v) for v in value)
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError
    except (TypeError, ValueError):
        raise FieldError(
            f"{what} must be two numbers [east, north] in metres, got {value!r}"
        ) from None
    return x, y
