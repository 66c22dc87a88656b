"""Shared set-up of the MDGPS tests: a small, fast configuration on the point-mass env."""

from __future__ import annotations

from typing import Any

import pytest

#: A few-second MDGPS configuration on PointMass-v0 for behaviour (not learning) tests.
FAST: dict[str, Any] = dict(
    n_iterations=3,
    n_samples=3,
    segment_steps=6,
    n_segments=2,
    segment_delay=1,
    policy_train_steps=20,
    batch_size=8,
    seed=3,
)


@pytest.fixture
def fast_kwargs() -> dict[str, Any]:
    return dict(FAST)
