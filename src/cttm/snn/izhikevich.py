"""The Izhikevich (2003) neuron: parameter arrays, the reset state and the 1 ms update.

The update here (docs/methods.md §4, step 5) is plain NumPy and
is what the reference loop uses. The fast engine in `simulate.py` writes the same formula
as a compiled scalar loop on purpose: two independent spellings of one equation, checked
against each other and against the outside oracle `snn_v1.npz` by the tests.
"""

from __future__ import annotations

import numpy as np

from cttm._types import FloatArray
from cttm.config import NetworkConfig

__all__ = [
    "SPIKE_THRESHOLD_MV",
    "neuron_parameter_arrays",
    "reset_state",
    "izhikevich_step",
]

SPIKE_THRESHOLD_MV = 30.0  # Izhikevich 2003: the spike peak / detection threshold


def neuron_parameter_arrays(
    config: NetworkConfig,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Per-neuron (a, b, c, d) of a network: excitatory neurons first, then inhibitory.

    Parameters
    ----------
    config : NetworkConfig
        Supplies the counts and the two parameter presets (RS and LTS by default, §IV-A).

    Returns
    -------
    a, b, c, d : ndarray of shape (N,), dtype float64
        N = n_excitatory + n_inhibitory.
    """
    n_exc, n_inh = config.n_excitatory, config.n_inhibitory
    out = []
    for name in ("a", "b", "c", "d"):
        exc = getattr(config.excitatory, name)
        inh = getattr(config.inhibitory, name)
        out.append(np.concatenate([np.full(n_exc, exc), np.full(n_inh, inh)]).astype(np.float64))
    return out[0], out[1], out[2], out[3]


def reset_state(b: FloatArray, v_init_mv: float) -> tuple[FloatArray, FloatArray]:
    """The initial / reset state of spnet: v = v_init, u = b·v.

    Parameters
    ----------
    b : ndarray of shape (N,)
    v_init_mv : float

    Returns
    -------
    v, u : ndarray of shape (N,), dtype float64
    """
    v = np.full(b.shape[0], float(v_init_mv))
    return v, b * v


def izhikevich_step(
    v: FloatArray, u: FloatArray, current: FloatArray, a: FloatArray, b: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Advance membrane potential v and recovery u by one 1 ms step.

    Two 0.5 ms Euler half-steps of v, then one step of u (spnet, Izhikevich 2003), in the
    exact operation order of docs/methods.md §4 (step 5). NumPy evaluates each
    operation separately, so no multiply-add is fused. A pure function: inputs are not
    modified.

    Parameters
    ----------
    v, u : float or ndarray of shape (N,)
        Membrane potential (mV) and recovery variable.
    current : float or ndarray of shape (N,)
        Input current I of this step.
    a, b : float or ndarray of shape (N,)
        Neuron parameters.

    Returns
    -------
    v, u : same type as the inputs
    """
    v = v + 0.5 * ((0.04 * v + 5.0) * v + 140.0 - u + current)
    v = v + 0.5 * ((0.04 * v + 5.0) * v + 140.0 - u + current)
    u = u + a * (b * v - u)
    return v, u
