"""The wiring of one CTTM network: the `Network` record and `build_network` (§IV-A; spnet).

A network is plain arrays in a frozen record: slot m of neuron i is a synapse to
``post[i, m]`` with delay ``delay_ms[i, m]`` and weight ``weights[i, m]``, plus the
per-neuron Izhikevich parameters. Nothing here simulates; `simulate.py` and `reference.py`
take a `Network` and return new ones.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from cttm._types import FloatArray, IntArray
from cttm.config import NetworkConfig
from cttm.exceptions import ConfigError, DataError
from cttm.snn.izhikevich import neuron_parameter_arrays

__all__ = ["Network", "build_network"]


def _frozen_array(value: Any, dtype: type, name: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=dtype, copy=True)
    except (TypeError, ValueError):
        raise DataError(
            f"Network field '{name}' must be numeric. Got {type(value).__name__}."
        ) from None
    arr.setflags(write=False)
    return arr


# Loading bounds: far above the paper's networks (250 neurons, delays ≤ 20 ms), low enough
# that a forged model file cannot make the simulator allocate or loop without end.
MAX_STORED_NEURONS = 100_000
MAX_STORED_DELAY_MS = 1_000


@dataclass(frozen=True, kw_only=True, eq=False)
class Network:
    """One Izhikevich network with axonal delays (§IV-A).

    Arrays are copied and made read-only on construction, so a `Network` never changes;
    training returns a new one (`with_weights`).

    Parameters
    ----------
    post : ndarray of shape (N, M), int
        Target neuron of slot m of neuron i.
    delay_ms : ndarray of shape (N, M), int
        Axonal delay D ≥ 1 of each synapse; a spike detected at step t_f arrives in the
        input of step t_f + D − 1 (spnet convention, docs/methods.md §4).
    weights : ndarray of shape (N, M), float64
        Synaptic weights s; excitatory rows are plastic in [0, w_max], inhibitory fixed.
    a, b, c, d : ndarray of shape (N,), float64
        Izhikevich parameters of each neuron.
    n_excitatory : int
        Neurons 0..n_excitatory−1 are excitatory, the rest inhibitory.
    w_max : float
        Weight cap applied by STDP (§IV-A: 10).
    v_init_mv : float
        Initial / reset membrane potential (u = b·v), spnet: −65.
    """

    post: IntArray
    delay_ms: IntArray
    weights: FloatArray
    a: FloatArray
    b: FloatArray
    c: FloatArray
    d: FloatArray
    n_excitatory: int
    w_max: float = 10.0
    v_init_mv: float = -65.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name, dtype in (("post", np.int64), ("delay_ms", np.int64), ("weights", np.float64)):
            set_(self, name, _frozen_array(getattr(self, name), dtype, name))
        for name in ("a", "b", "c", "d"):
            set_(self, name, _frozen_array(getattr(self, name), np.float64, name))
        if self.post.ndim != 2:
            raise DataError(f"Network 'post' must have shape (N, M). Got shape {self.post.shape}.")
        n, m = self.post.shape
        for name in ("delay_ms", "weights"):
            if getattr(self, name).shape != (n, m):
                raise DataError(
                    f"Network '{name}' must have the shape of 'post' {(n, m)}. "
                    f"Got shape {getattr(self, name).shape}."
                )
        for name in ("a", "b", "c", "d"):
            if getattr(self, name).shape != (n,):
                raise DataError(
                    f"Network '{name}' must have shape ({n},), one value per neuron. "
                    f"Got shape {getattr(self, name).shape}."
                )
        if self.post.size and (self.post.min() < 0 or self.post.max() >= n):
            raise DataError(
                f"Network 'post' must hold neuron indices in [0, {n}). "
                f"Got values in [{self.post.min()}, {self.post.max()}]."
            )
        if self.delay_ms.size and self.delay_ms.min() < 1:
            raise DataError(
                f"Network 'delay_ms' must be >= 1 ms. Got a minimum of {self.delay_ms.min()}."
            )
        if not np.all(np.isfinite(self.weights)):
            raise DataError("Network 'weights' must be finite. Got a non-finite weight.")
        if isinstance(self.n_excitatory, bool) or not 0 <= int(self.n_excitatory) <= n:
            raise DataError(
                f"Network 'n_excitatory' must be an int in [0, {n}]. Got {self.n_excitatory!r}."
            )
        set_(self, "n_excitatory", int(self.n_excitatory))
        set_(self, "w_max", float(self.w_max))
        set_(self, "v_init_mv", float(self.v_init_mv))

    @property
    def n_neurons(self) -> int:
        """N, the number of neurons."""
        return int(self.post.shape[0])

    @property
    def n_synapses(self) -> int:
        """M, the number of post-synaptic slots per neuron."""
        return int(self.post.shape[1])

    @property
    def max_delay_ms(self) -> int:
        """The longest axonal delay (0 for a network without synapses)."""
        return int(self.delay_ms.max()) if self.delay_ms.size else 0

    def with_weights(self, weights: FloatArray) -> Network:
        """A copy of this network with new synaptic weights of shape (N, M)."""
        return dataclasses.replace(self, weights=weights)

    # -- stored state (model files) ------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The network as named arrays (numbers only), for model files (`from_arrays`)."""
        arrays = {name: np.asarray(getattr(self, name))
                  for name in ("post", "delay_ms", "weights", "a", "b", "c", "d")}
        arrays["scalars"] = np.array([self.n_excitatory, self.w_max, self.v_init_mv],
                                     dtype=np.float64)
        return arrays

    @classmethod
    def from_arrays(cls, arrays: Any) -> Network:
        """The network stored by `to_arrays`, every array checked (DataError)."""
        from cttm._validation import stored_array

        owner = "network"
        post = stored_array(arrays, "post", kind="i", shape=(None, None), owner=owner)
        n, m = post.shape
        if n > MAX_STORED_NEURONS:
            raise DataError(f"The stored network has {n} neurons, more than "
                            f"{MAX_STORED_NEURONS}.")
        delay = stored_array(arrays, "delay_ms", kind="i", shape=(n, m), owner=owner)
        if delay.size and delay.max() > MAX_STORED_DELAY_MS:
            raise DataError(f"The stored network has a delay of {delay.max()} ms, more than "
                            f"{MAX_STORED_DELAY_MS} ms.")
        neuron = {k: stored_array(arrays, k, kind="f", shape=(n,), finite=True, owner=owner)
                  for k in ("a", "b", "c", "d")}
        scalars = stored_array(arrays, "scalars", kind="f", shape=(3,), finite=True,
                               owner=owner)
        if scalars[0] != int(scalars[0]):
            raise DataError("The stored network's n_excitatory is not an integer.")
        weights = stored_array(arrays, "weights", kind="f", shape=(n, m), owner=owner)
        return cls(post=post, delay_ms=delay, weights=weights, **neuron,
                   n_excitatory=int(scalars[0]), w_max=float(scalars[1]),
                   v_init_mv=float(scalars[2]))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Network):
            return NotImplemented
        return all(
            np.array_equal(getattr(self, f.name), getattr(other, f.name))
            for f in dataclasses.fields(self)
        )

    __hash__ = None  # type: ignore[assignment]


def build_network(config: NetworkConfig, rng: np.random.Generator) -> Network:
    """Draw the random wiring of one network (§IV-A; spnet).

    Each neuron gets ``config.n_synapses`` distinct targets other than itself; an
    excitatory neuron may target any neuron, an inhibitory one only excitatory neurons
    (``inhibitory_targets="excitatory"``, spnet) or any (``"any"``). Delays are drawn per
    synapse uniformly from {min_delay_ms, …, max_delay_ms}; weights start at
    ``w_excitatory`` / ``w_inhibitory``.

    Parameters
    ----------
    config : NetworkConfig
    rng : numpy.random.Generator
        The only source of randomness; the same seed gives the same network.

    Returns
    -------
    Network

    Examples
    --------
    >>> net = build_network(NetworkConfig(), np.random.default_rng(0))
    >>> net.post.shape, int(net.delay_ms.min()) >= 1, int(net.delay_ms.max()) <= 20
    ((250, 25), True, True)
    """
    if not isinstance(config, NetworkConfig):
        raise ConfigError(f"config must be a NetworkConfig. Got {type(config).__name__}.")
    if not isinstance(rng, np.random.Generator):
        raise ConfigError(
            f"rng must be a numpy.random.Generator (np.random.default_rng(seed)). "
            f"Got {type(rng).__name__}."
        )
    n_exc, n, m = config.n_excitatory, config.n_neurons, config.n_synapses
    post = np.empty((n, m), dtype=np.int64)
    for i in range(n):
        limit = n_exc if (i >= n_exc and config.inhibitory_targets == "excitatory") else n
        candidates = np.delete(np.arange(limit), i) if i < limit else np.arange(limit)
        post[i] = rng.choice(candidates, size=m, replace=False)
    delay_ms = rng.integers(config.min_delay_ms, config.max_delay_ms + 1, size=(n, m))
    weights = np.empty((n, m), dtype=np.float64)
    weights[:n_exc] = config.w_excitatory
    weights[n_exc:] = config.w_inhibitory
    a, b, c, d = neuron_parameter_arrays(config)
    return Network(
        post=post,
        delay_ms=delay_ms,
        weights=weights,
        a=a,
        b=b,
        c=c,
        d=d,
        n_excitatory=n_exc,
        w_max=config.w_max,
        v_init_mv=config.v_init,
    )

