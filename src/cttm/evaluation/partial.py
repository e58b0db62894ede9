"""Partial observations X_k^τ of ragged event batches (§III)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cttm.data.events import prefix_length

__all__ = ["prefix_length", "prefix_lengths", "truncate_events"]


def prefix_lengths(lengths: np.ndarray, tau: float) -> np.ndarray:
    """n_τ = max(1, ceil(τ·L_k)) for every event length L_k."""
    return np.array([prefix_length(int(n), tau) for n in np.asarray(lengths)], dtype=np.int64)


def truncate_events(X: Sequence[np.ndarray], tau: float) -> list[np.ndarray]:
    """The first max(1, ceil(τ·L_k)) samples of each event matrix (views, no copies)."""
    return [np.asarray(x)[: prefix_length(len(x), tau)] for x in X]
