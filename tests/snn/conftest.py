"""Shared fixtures of the snn tests: the outside oracle and small seeded workloads."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cttm.config import NeuronParams
from cttm.snn import Network

ORACLE_PATH = Path(__file__).resolve().parents[1] / "data" / "snn_v1.npz"


@pytest.fixture(scope="session")
def oracle() -> dict[str, np.ndarray]:
    """The arrays of snn_v1.npz (docs/methods.md §4)."""
    with np.load(ORACLE_PATH) as data:
        return {k: data[k] for k in data.files}


@pytest.fixture(scope="session")
def oracle_network(oracle: dict[str, np.ndarray]) -> Network:
    """The oracle's network with its initial weights."""
    return Network(
        post=oracle["post"], delay_ms=oracle["delay"], weights=oracle["w_initial"],
        a=oracle["a"], b=oracle["b"], c=oracle["c"], d=oracle["d"], n_excitatory=200,
    )


def tiny_network(post, delay_ms, weights, params: list[NeuronParams], n_excitatory: int):
    """A hand-wired network: row i of post / delay_ms / weights are neuron i's slots."""
    n = len(params)
    return Network(
        post=np.asarray(post, dtype=np.int64).reshape(n, -1),
        delay_ms=np.asarray(delay_ms, dtype=np.int64).reshape(n, -1),
        weights=np.asarray(weights, dtype=np.float64).reshape(n, -1),
        a=[p.a for p in params], b=[p.b for p in params],
        c=[p.c for p in params], d=[p.d for p in params],
        n_excitatory=n_excitatory,
    )


def random_levels(rng: np.random.Generator, n_events: int, low: int = 10, high: int = 40,
                  n_levels: int = 40) -> list[np.ndarray]:
    """Random quantised events of low..high-1 samples: a slow random walk over levels."""
    out = []
    for _ in range(n_events):
        n = int(rng.integers(low, high))
        walk = np.cumsum(rng.integers(-2, 3, size=n)) + rng.integers(0, n_levels)
        out.append(np.clip(walk, 0, n_levels - 1).astype(np.int64))
    return out


def random_level_neurons(rng: np.random.Generator, n_excitatory: int = 200,
                         n_levels: int = 40, per_level: int = 5) -> np.ndarray:
    """A seeded random partition of the excitatory neurons into ordered level groups."""
    return rng.permutation(n_excitatory)[: n_levels * per_level].reshape(n_levels, per_level)


def encode_schedule(levels: np.ndarray, level_neurons: np.ndarray, length_ms: int) -> np.ndarray:
    """The test's own encoder (§IV-B): sample j drives level_neurons[q_j, r] at ms 5j + r."""
    ext = np.full(length_ms, -1, dtype=np.int64)
    for j, q in enumerate(levels):
        if q >= 0:
            for r in range(level_neurons.shape[1]):
                ext[5 * j + r] = level_neurons[q, r]
    return ext


@pytest.fixture()
def helpers():
    """The helper functions above, for tests in other files of this folder."""

    class H:
        tiny_network = staticmethod(tiny_network)
        random_levels = staticmethod(random_levels)
        random_level_neurons = staticmethod(random_level_neurons)
        encode_schedule = staticmethod(encode_schedule)

    return H


@pytest.fixture(scope="session")
def trained_network() -> Network:
    """One paper-sized network after 200 STDP presentations of random level sequences."""
    from cttm.config import NetworkConfig, TrainingConfig
    from cttm.snn.simulate import train_network
    from cttm.snn.topology import build_network

    rng = np.random.default_rng(5)
    net = build_network(NetworkConfig(), rng)
    levels = random_levels(rng, 40)
    return train_network(net, levels, random_level_neurons(rng),
                         training_config=TrainingConfig(n_presentations=200), rng=rng)
