"""Spike-timing-dependent plasticity rules of spnet (§IV-C.1; docs/methods.md §5).

Plain NumPy spellings of the STDP pieces that act on whole arrays: the once-a-second
weight update and the per-ms trace decay. The per-spike parts (potentiation when the
post-synaptic neuron fires, depression when a spike is delivered) live inside the step
loops because they depend on the event order; the conventions are in `reference.py`.
"""

from __future__ import annotations

import numpy as np

from cttm._types import FloatArray
from cttm.config import STDPConfig

__all__ = ["ltd_factor", "decay_traces", "apply_weight_update"]


def ltd_factor(config: STDPConfig) -> float:
    """The depression amplitude as a multiple of the pre-synaptic trace (spnet: 1.2).

    spnet keeps one trace per neuron, set to 0.1 at a spike, and depresses by 1.2 × that
    trace; the oracle does the same, so we multiply rather than keep a second trace of
    0.12 (the two differ in the last bit after decay).
    """
    return config.post_trace / config.pre_trace


def decay_traces(trace: FloatArray, config: STDPConfig) -> FloatArray:
    """trace(t + 1) = decay · trace(t) (τ = 20 ms in spnet: decay 0.95).

    Parameters
    ----------
    trace : ndarray of shape (N,)

    Returns
    -------
    ndarray of shape (N,), a new array
    """
    return config.trace_decay * trace


def apply_weight_update(
    weights: FloatArray,
    sd: FloatArray,
    n_excitatory: int,
    w_max: float,
    config: STDPConfig,
) -> tuple[FloatArray, FloatArray]:
    """The once-per-update-interval weight change of spnet.

    Excitatory rows: s ← clip(bias + s + sd, 0, w_max), then sd ← decay · sd. Inhibitory
    rows are left as they are (§IV-A: their weight stays −5).

    Parameters
    ----------
    weights, sd : ndarray of shape (N, M)
        Weights s and accumulated weight derivatives sd.
    n_excitatory : int
    w_max : float
    config : STDPConfig

    Returns
    -------
    weights, sd : ndarray of shape (N, M), new arrays
    """
    weights = weights.copy()
    sd = sd.copy()
    exc = slice(0, n_excitatory)
    weights[exc] = np.clip(config.weight_bias + weights[exc] + sd[exc], 0.0, w_max)
    sd[exc] = config.derivative_decay * sd[exc]
    return weights, sd
