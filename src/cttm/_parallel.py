"""Thread pools: one helper for the compiled kernels and the SVM fits, and the BLAS limit.

The simulator's and the spike-string matcher's numba kernels run with ``nogil=True`` and
libsvm's fit releases the GIL too, so plain threads use every core without copying
networks or kernel matrices into worker processes. Results never depend on the number of
threads: every task writes its own output, and results come back in task order.

BLAS (OpenBLAS, MKL) is held at one thread while models are fitted and run
(`single_thread_blas`, through threadpoolctl). The matrices here are small (a logistic
regression on 10³ rows × 10² statistics, an SVM's decision on a few hundred support
vectors), and a multi-threaded BLAS spends more on waking and syncing its threads than on
the arithmetic: on this project's 2-core machine one fold of prefix-lr on the hri dataset
took 36 s with OpenBLAS's 2 threads and 3 s with one (L-BFGS-B's many tiny BLAS calls).
Worker processes of joblib's loky backend already run BLAS single-threaded; the limit
makes a sequential run (`--n-jobs 1`, `cttm train`, the live loop) behave the same way. A
limit reaches only libraries already loaded, so the `cttm` console script also sets
OPENBLAS_NUM_THREADS, MKL_NUM_THREADS and BLIS_NUM_THREADS to 1 (unless set) before numpy
and scipy load theirs.
"""

from __future__ import annotations

import contextlib
import itertools
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar

import numpy as np

from cttm._validation import check_positive_int

__all__ = ["chunk_bounds", "resolve_n_jobs", "single_thread_blas", "thread_map"]

T = TypeVar("T")


def resolve_n_jobs(n_jobs: Any) -> int:
    """Threads to use: −1 means every core; otherwise a positive int (ConfigError if not)."""
    if n_jobs == -1:
        return os.cpu_count() or 1
    return check_positive_int(n_jobs, "n_jobs")


def chunk_bounds(n_items: int, n_parts: int) -> list[tuple[int, int]]:
    """Split range(n_items) into at most n_parts contiguous, non-empty (start, stop) chunks."""
    bounds = np.linspace(0, n_items, min(n_parts, max(n_items, 1)) + 1).astype(int)
    return [(int(s), int(e)) for s, e in itertools.pairwise(bounds) if e > s]


def thread_map(fn: Callable[..., T], args_list: Sequence[tuple[Any, ...]],
               n_jobs: int) -> list[T]:
    """[fn(*args) for args in args_list], in threads when n_jobs > 1, in order.

    `n_jobs` is a resolved count (see `resolve_n_jobs`). With one thread or one task the
    calls run inline, so a single-threaded run has no pool overhead.
    """
    if n_jobs == 1 or len(args_list) <= 1:
        return [fn(*args) for args in args_list]
    with ThreadPoolExecutor(max_workers=min(n_jobs, len(args_list))) as pool:
        return list(pool.map(lambda args: fn(*args), args_list))


@contextlib.contextmanager
def single_thread_blas() -> Iterator[None]:
    """Hold every loaded BLAS library at one thread while the block runs (module docstring).

    Nested uses are harmless; the previous limits come back on exit. Other thread pools
    (numba's, OpenMP's, the ones `thread_map` starts) are left as they are.
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield
