"""Level → neuron map and the stimulus schedule that drives a network (§IV-B, docs/methods.md §3).

Each of the V = 40 levels owns 5 excitatory neurons, drawn as a seeded random partition of
the 200 excitatory neurons (Beyeler 2013: "one level maps to 5 randomly chosen neurons").
When sample j of an event has level q_j, the 5 neurons of group q_j are stimulated one by
one at 1 ms intervals: neuron r (r = 0..4) of the group gets I = 20 during the 1 ms at
simulation time 5j + r. Inhibitory neurons are never driven.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cttm._types import IntArray
from cttm._validation import check_positive_int
from cttm.exceptions import ConfigError, DataError

__all__ = ["level_neuron_map", "stimulus_schedule"]


def level_neuron_map(
    n_levels: int = 40,
    neurons_per_level: int = 5,
    n_excitatory: int = 200,
    *,
    rng: Any,
) -> IntArray:
    """A seeded random partition of the excitatory neurons into V ordered groups.

    Row q lists the neurons of level q in stimulation order r = 0..4 (the order is part of
    the random draw). With V · 5 < n_excitatory some neurons belong to no level.

    Parameters
    ----------
    n_levels : int
        V (40, §IV-B).
    neurons_per_level : int
        Neurons per level (5, §IV-B).
    n_excitatory : int
        Excitatory neurons 0..n_excitatory−1 to draw from (200, §IV-A).
    rng : numpy.random.Generator or int or SeedSequence
        The source of randomness (required: no hidden global state).

    Returns
    -------
    ndarray of int64, shape (V, neurons_per_level)
        Distinct neuron indices in [0, n_excitatory).

    Examples
    --------
    >>> m = level_neuron_map(rng=0)
    >>> m.shape, len(np.unique(m)), int(m.min()), int(m.max())
    ((40, 5), 200, 0, 199)
    """
    n_levels = check_positive_int(n_levels, "n_levels")
    per = check_positive_int(neurons_per_level, "neurons_per_level")
    n_exc = check_positive_int(n_excitatory, "n_excitatory")
    if n_levels * per > n_exc:
        raise ConfigError(
            f"{n_levels} levels × {per} neurons need {n_levels * per} excitatory neurons but "
            f"the network has {n_exc}."
        )
    generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    return generator.permutation(n_exc)[: n_levels * per].reshape(n_levels, per).astype(np.int64)


def stimulus_schedule(
    levels: Any, level_neurons: Any, sample_period_ms: int = 5
) -> IntArray:
    """The (time ms, neuron) stimulation pairs for one quantised feature sequence.

    Sample j (level q_j) drives neuron ``level_neurons[q_j, r]`` during the 1 ms starting
    at ``sample_period_ms · j + r``, for r = 0..neurons_per_level − 1 (§IV-B).

    Parameters
    ----------
    levels : array-like of int, shape (n,)
        Quantised levels q_0..q_{n−1} of one feature, in [0, V − 1].
    level_neurons : ndarray of int, shape (V, neurons_per_level)
        From `level_neuron_map`.
    sample_period_ms : int
        Milliseconds per sample (5 = 1 ms per neuron of a level); at least
        neurons_per_level so that samples do not overlap.

    Returns
    -------
    ndarray of int64, shape (n · neurons_per_level, 2)
        Rows (t_ms, neuron), sorted by time.

    Examples
    --------
    >>> groups = np.array([[10, 11, 12, 13, 14], [20, 21, 22, 23, 24]])
    >>> stimulus_schedule([1, 0], groups).tolist()[:6]
    [[0, 20], [1, 21], [2, 22], [3, 23], [4, 24], [5, 10]]
    """
    table = np.asarray(level_neurons)
    if table.ndim != 2 or table.shape[0] == 0 or table.dtype.kind not in "iu":
        raise DataError(
            "level_neurons must be an int array of shape (V, neurons_per_level). Got "
            f"shape {table.shape} and dtype {table.dtype}."
        )
    n_levels, per = table.shape
    period = check_positive_int(sample_period_ms, "sample_period_ms")
    if per > period:
        raise ConfigError(
            f"{per} neurons per level cannot be stimulated 1 ms apart within a "
            f"{period} ms sample period."
        )
    q = np.asarray(levels)
    if q.ndim != 1:
        raise DataError(f"levels must be a 1-D array of levels. Got shape {q.shape}.")
    if q.size and q.dtype.kind not in "iu":
        raise DataError(f"levels must be integers in [0, {n_levels - 1}]. Got dtype {q.dtype}.")
    if q.size and (q.min() < 0 or q.max() >= n_levels):
        bad = int(q[(q < 0) | (q >= n_levels)][0])
        raise DataError(
            f"levels must lie in [0, {n_levels - 1}] (V = {n_levels}). Got level {bad}."
        )
    q = q.astype(np.int64)
    times = period * np.arange(q.size, dtype=np.int64)[:, None] + np.arange(per)[None, :]
    neurons = table[q].astype(np.int64)
    return np.column_stack([times.ravel(), neurons.reshape(-1)]).astype(np.int64)
