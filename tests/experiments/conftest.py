"""Test configuration of sb3_mdgps.experiments: single-threaded BLAS (small matrices on a
shared machine run faster on one thread than on several)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from threadpoolctl import threadpool_limits


@pytest.fixture(autouse=True)
def _single_threaded_blas() -> Iterator[None]:
    with threadpool_limits(limits=1, user_api="blas"):
        yield
