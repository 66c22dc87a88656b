"""Validation shared by the hardware effects' models (motor lag, routing friction)."""

from __future__ import annotations

import math


def check_constants(*constants: tuple[str, float, bool]) -> None:
    """Raise a ValueError naming the first ``(name, value, positive)`` whose value is not a
    finite number (not a bool) that is > 0 (``positive``) or >= 0."""
    for name, value, positive in constants:
        if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                and math.isfinite(value) and (value > 0 if positive else value >= 0)):
            kind = "> 0" if positive else ">= 0"
            raise ValueError(f"{name} must be a finite number {kind}, got {value!r}")
