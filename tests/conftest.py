"""Test-suite set-up shared by every folder: one torch thread and one BLAS thread.

The matrices and networks in these tests are small; on a shared machine a multi-threaded BLAS
or torch pool spends far longer synchronising than computing (a 10 x 10 triangular solve took
12.5 ms instead of 28 us, an S-step minibatch 53 ms instead of 1 ms).
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import scipy.linalg  # noqa: F401  (load the BLAS libraries so the limit below applies to them)
import sklearn.mixture  # noqa: F401
import torch as th
from threadpoolctl import threadpool_limits


@pytest.fixture(autouse=True, scope="session")
def _single_thread() -> Iterator[None]:
    before = th.get_num_threads()
    th.set_num_threads(1)
    with threadpool_limits(limits=1):
        yield
    th.set_num_threads(before)
