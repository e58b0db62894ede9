"""The Normalised Histogram of Neuron Firings (NHNF) descriptor (§IV-C.3, eq. 4).

For a response G ∈ {0,1}^{N×T} the N neurons are split into B bins of consecutive
indices, bin b covering neurons [b·N/B, (b+1)·N/B); h_b = (firings in bin b) / T.
Dividing by T makes the descriptor comparable across events of different length. The
descriptors of the m per-feature networks are concatenated into H_k (m·B values).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cttm._types import FloatArray, IntArray
from cttm.exceptions import ConfigError, DataError

__all__ = ["bin_edges", "concatenate_descriptors", "nhnf", "nhnf_from_counts"]


def bin_edges(n_neurons: int, n_bins: int) -> IntArray:
    """Neuron-index edges of the B bins: bin b is [edges[b], edges[b+1]).

    >>> bin_edges(250, 50)[:4].tolist()
    [0, 5, 10, 15]
    """
    if n_bins < 1 or n_neurons < n_bins:
        raise ConfigError(
            f"NHNF needs 1 <= n_bins <= n_neurons. Got n_bins={n_bins}, n_neurons={n_neurons}."
        )
    return (np.arange(n_bins + 1) * n_neurons) // n_bins


def nhnf_from_counts(counts: np.ndarray, durations_ms: np.ndarray, n_bins: int = 50) -> FloatArray:
    """NHNF of R responses from their per-neuron spike counts.

    Parameters
    ----------
    counts : ndarray of shape (R, N), or (m, R, N) for m networks of N neurons each
        Spikes of each neuron in each response (Σ_t G(n, t)).
    durations_ms : ndarray of shape (R,), or (m, R)
        T of each response.
    n_bins : int
        B (§V-C: 50).

    Returns
    -------
    ndarray of shape (R, B), or (m, R, B)
        h_b = (Σ_{n in bin b} Σ_t G(n, t)) / T.

    Examples
    --------
    >>> counts = np.array([[1, 0, 2, 3]])
    >>> nhnf_from_counts(counts, np.array([10]), n_bins=2).tolist()
    [[0.1, 0.5]]
    """
    counts = np.asarray(counts)
    durations = np.asarray(durations_ms, dtype=np.float64)
    if counts.ndim == 2:
        durations = durations.ravel()
    if counts.ndim not in (2, 3) or durations.shape != counts.shape[:-1]:
        raise DataError(
            f"counts must be (R, N) or (m, R, N) with one duration per response. Got "
            f"{counts.shape} and {durations.shape}."
        )
    if np.any(durations <= 0):
        raise DataError("Every response needs a positive duration T.")
    edges = bin_edges(counts.shape[-1], n_bins)
    binned = np.add.reduceat(counts.astype(np.float64), edges[:-1], axis=-1)
    return binned / durations[..., None]


def nhnf(
    spikes: np.ndarray,
    durations_ms: np.ndarray,
    *,
    n_neurons: int = 250,
    n_bins: int = 50,
) -> FloatArray:
    """NHNF of R responses given as one spike list.

    Parameters
    ----------
    spikes : ndarray of shape (K, 3), int
        (response, t_ms, neuron) of every spike.
    durations_ms : ndarray of shape (R,)
    n_neurons : int
        N (§IV-A: 250).
    n_bins : int
        B (§V-C: 50).

    Returns
    -------
    ndarray of shape (R, B)

    Examples
    --------
    >>> spikes = np.array([[0, 3, 0], [0, 9, 4], [1, 2, 7]])
    >>> nhnf(spikes, np.array([10, 20]), n_neurons=8, n_bins=2).tolist()
    [[0.1, 0.1], [0.0, 0.05]]
    """
    spikes = np.asarray(spikes)
    durations = np.asarray(durations_ms).ravel()
    n_resp = durations.shape[0]
    if spikes.size == 0:
        spikes = np.zeros((0, 3), dtype=np.int64)
    if spikes.ndim != 2 or spikes.shape[1] != 3:
        raise DataError(f"spikes must have shape (K, 3). Got {spikes.shape}.")
    if spikes.size and (spikes[:, 0].min() < 0 or spikes[:, 0].max() >= n_resp):
        raise DataError(f"spikes refer to responses outside [0, {n_resp}).")
    if spikes.size and (spikes[:, 2].min() < 0 or spikes[:, 2].max() >= n_neurons):
        raise DataError(f"spikes must have neuron indices in [0, {n_neurons}).")
    flat = spikes[:, 0].astype(np.int64) * n_neurons + spikes[:, 2].astype(np.int64)
    counts = np.bincount(flat, minlength=n_resp * n_neurons).reshape(n_resp, n_neurons)
    return nhnf_from_counts(counts, durations, n_bins)


def concatenate_descriptors(per_feature: Sequence[np.ndarray]) -> FloatArray:
    """H_k: the per-feature NHNF blocks side by side, (R, m·B) for m blocks of (R, B)."""
    blocks = [np.asarray(b, dtype=np.float64) for b in per_feature]
    if not blocks:
        raise DataError("No descriptor blocks to concatenate.")
    rows = {b.shape[0] for b in blocks}
    if len(rows) != 1 or any(b.ndim != 2 for b in blocks):
        shapes = [b.shape for b in blocks]
        raise DataError(f"Descriptor blocks must be 2-D with equal rows. Got {shapes}.")
    return np.hstack(blocks)
