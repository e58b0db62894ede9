"""The one τ-prefix rule of the project: the partial observation X_k^τ (§III).

n_τ = max(1, ceil(τ·L_k)) samples of an event of L_k samples. Every layer (data,
models, evaluation, streaming, benchmarks) calls these functions; no other copy exists.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["prefix_length", "prefix_lengths", "truncate_events"]

# τ·L_k can land just above an integer through floating-point error
# (0.3 · 10 = 3.0000000000000004 would otherwise give 4 samples).
_GUARD = 1e-9


def prefix_length(n_samples: int, tau: float) -> int:
    """Samples in the τ-prefix of an event of `n_samples`: n_τ = max(1, ceil(τ·L_k)).

    >>> [prefix_length(10, t) for t in (0.1, 0.3, 0.35, 1.0)]
    [1, 3, 4, 10]
    >>> prefix_length(7, 0.01)
    1
    """
    return max(1, math.ceil(tau * n_samples - _GUARD))


def prefix_lengths(lengths: Sequence[int] | np.ndarray, tau: float) -> np.ndarray:
    """n_τ for every event length L_k, as an int64 array.

    >>> prefix_lengths([10, 20, 39], 0.3).tolist()
    [3, 6, 12]
    """
    return np.array([prefix_length(int(n), tau) for n in np.asarray(lengths)], dtype=np.int64)


def truncate_events(events: Sequence[np.ndarray], tau: float) -> list[np.ndarray]:
    """The τ-prefix X_k^τ of every event matrix (views, no copies)."""
    return [x[: prefix_length(x.shape[0], tau)] for x in events]
