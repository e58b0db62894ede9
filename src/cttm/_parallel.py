"""One thread-pool helper for the compiled kernels and the SVM fits (foundation layer).

The simulator's and the spike-string matcher's numba kernels run with ``nogil=True`` and
libsvm's fit releases the GIL too, so plain threads use every core without copying
networks or kernel matrices into worker processes. Results never depend on the number of
threads: every task writes its own output, and results come back in task order.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar

import numpy as np

from cttm._validation import check_positive_int

__all__ = ["chunk_bounds", "resolve_n_jobs", "thread_map"]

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
