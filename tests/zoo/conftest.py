"""Test configuration of the runner: one torch and BLAS thread (small networks on a shared
machine train faster unthreaded), and tiny configs written per test."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import torch as th
from threadpoolctl import threadpool_limits


@pytest.fixture(autouse=True)
def _single_thread() -> Iterator[None]:
    before = th.get_num_threads()
    th.set_num_threads(1)
    with threadpool_limits(limits=1):
        yield
    th.set_num_threads(before)
