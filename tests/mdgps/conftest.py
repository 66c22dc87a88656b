"""Shared set-up of the MDGPS tests: single-threaded torch and BLAS (small matrices are far
slower with several threads on a shared machine: busy-waiting pools) and a small, fast
configuration on the point-mass env."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
import scipy.linalg  # noqa: F401  (load the BLAS libraries so the limit below applies)
import sklearn.mixture  # noqa: F401
import torch as th
from threadpoolctl import threadpool_limits


@pytest.fixture(autouse=True, scope="module")
def _single_thread() -> Iterator[None]:
    n = th.get_num_threads()
    th.set_num_threads(1)
    with threadpool_limits(limits=1):
        yield
    th.set_num_threads(n)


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
