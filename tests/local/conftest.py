"""Test configuration of sb3_mdgps.local: single-threaded BLAS.

The matrices here are small (tens to a few hundred rows); a multi-threaded BLAS on a shared
machine spends far longer synchronising its threads than computing (30x measured on 2 busy
cores), so every test of this folder runs with one BLAS thread.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from threadpoolctl import threadpool_limits


@pytest.fixture(autouse=True)
def _single_threaded_blas() -> Iterator[None]:
    with threadpool_limits(limits=1, user_api="blas"):
        yield
