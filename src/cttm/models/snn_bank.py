"""The SNN bank of CTTM: one STDP-trained Izhikevich network per selected feature (§IV-B).

Each network has its own seed (topology, level → neuron map, presentation order), spawned
from one `SeedSequence`, so a bank is a function of (training levels, configs, seed).
Responses of many τ-prefixes of each event come from one pass per event
(`simulate_prefix_responses`), and NHNF descriptors are made from them (§IV-C.3).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cttm.config import (
    CTTMConfig,
    DescriptorConfig,
    NetworkConfig,
    QuantizeConfig,
    STDPConfig,
    TrainingConfig,
)
from cttm.descriptors.nhnf import nhnf_from_counts
from cttm.encoding.mapping import level_neuron_map
from cttm.encoding.quantize import PercentileQuantizer
from cttm.exceptions import ConfigError, DataError
from cttm.features.extractor import FeatureExtractor
from cttm.features.filterbank import filter_reach
from cttm.snn.raster import RasterBatch
from cttm.snn.simulate import (
    ResponseState,
    advance_responses,
    response_durations_ms,
    simulate_prefix_counts,
    simulate_prefix_responses,
    start_response,
    train_networks,
)
from cttm.snn.topology import Network, build_network

__all__ = ["SNNBank", "SpikingFrontEnd", "SpikingPrefix", "checked_sample", "fit_snn_front_end",
           "prefix_levels", "prefix_lookahead", "presentation_order", "resolve_config",
           "restore_snn_front_end", "train_snn_bank"]


def presentation_order(n_patterns: int, n_presentations: int,
                       rng: np.random.Generator) -> np.ndarray:
    """Seeded random repeated order (§IV-C.1): shuffled passes over all training patterns.

    Every pattern is shown once per pass before any is repeated, so with fewer patterns
    than presentations each is seen ⌊P/n⌋ or ⌈P/n⌉ times, and with more, a random subset
    of P distinct patterns is seen once.
    """
    passes = -(-n_presentations // n_patterns)
    order = np.concatenate([rng.permutation(n_patterns) for _ in range(passes)])
    return order[:n_presentations].astype(np.int64)


@dataclass(frozen=True, eq=False)
class SNNBank:
    """Trained networks S_i and their level → neuron maps, one per selected feature."""

    networks: tuple[Network, ...]
    level_neurons: tuple[np.ndarray, ...]
    descriptor: DescriptorConfig = DescriptorConfig()
    sample_period_ms: int = 5
    stimulus_current: float = 20.0

    @property
    def n_features(self) -> int:
        return len(self.networks)

    def responses(self, prefix_levels: Sequence[Sequence[np.ndarray]], feature: int, *,
                  n_jobs: int = 1) -> RasterBatch:
        """Responses of network `feature` to prefix i of event e: `prefix_levels[e][i]` (n, m)."""
        column = [[np.asarray(p)[:, feature] for p in event] for event in prefix_levels]
        return simulate_prefix_responses(
            self.networks[feature], column, self.level_neurons[feature],
            tail_ms=self.descriptor.tail_ms, duration_ms=self.descriptor.fixed_duration_ms,
            n_jobs=n_jobs, stimulus_current=self.stimulus_current,
            sample_period_ms=self.sample_period_ms,
        )

    def descriptors(
        self,
        prefix_levels: Sequence[Sequence[np.ndarray]],
        *,
        n_jobs: int = 1,
        progress: Callable[[int, int], None] | None = None,
    ) -> np.ndarray:
        """NHNF descriptors H of every prefix of every event.

        Parameters
        ----------
        prefix_levels : sequence over events of sequences over prefixes of (n, m) int arrays
            Quantised prefixes (the same number of prefixes for every event).

        Returns
        -------
        ndarray of shape (n_prefixes, n_events, m · B)
        """
        n_events = len(prefix_levels)
        n_prefixes = {len(p) for p in prefix_levels}
        if len(n_prefixes) != 1:
            raise DataError("Every event needs the same number of prefixes.")
        (n_pre,) = n_prefixes
        B = self.descriptor.n_bins
        out = np.zeros((n_pre, n_events, self.n_features * B))
        # all networks in one call: the inputs are checked once, no spike lists are kept
        res = simulate_prefix_counts(
            self.networks, prefix_levels, self.level_neurons,
            tail_ms=self.descriptor.tail_ms, duration_ms=self.descriptor.fixed_duration_ms,
            n_jobs=n_jobs, stimulus_current=self.stimulus_current,
            sample_period_ms=self.sample_period_ms, progress=progress,
        )
        if len({c.shape[1] for c in res.counts}) == 1:  # networks of one size: all at once
            h = nhnf_from_counts(np.stack(res.counts), np.stack(res.durations_ms), B)
            out[res.prefix_index, res.event_index] = (
                h.transpose(1, 0, 2).reshape(h.shape[1], -1))
            return out
        for i in range(self.n_features):
            h = nhnf_from_counts(res.counts[i], res.durations_ms[i], B)
            out[res.prefix_index, res.event_index, i * B:(i + 1) * B] = h
        return out

    # -- stored state (model files) ------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The bank as named arrays: ``network{i}/...``, ``level_neurons{i}``, scalars."""
        arrays: dict[str, np.ndarray] = {}
        for i, (net, lv) in enumerate(zip(self.networks, self.level_neurons, strict=True)):
            for name, value in net.to_arrays().items():
                arrays[f"network{i}/{name}"] = value
            arrays[f"level_neurons{i}"] = np.asarray(lv, dtype=np.int64)
        arrays["scalars"] = np.array([len(self.networks), self.sample_period_ms,
                                      self.stimulus_current], dtype=np.float64)
        return arrays

    @classmethod
    def from_arrays(cls, arrays: Any, *, descriptor: DescriptorConfig,
                    n_levels: int) -> SNNBank:
        """The bank stored by `to_arrays`, every array checked (DataError).

        `n_levels` (V) and `descriptor` come from the model's config; each level → neuron
        map must have V rows of distinct excitatory neurons.
        """
        from cttm._validation import stored_array

        s = stored_array(arrays, "scalars", kind="f", shape=(3,), finite=True,
                         owner="SNN bank")
        n_networks, period = int(s[0]), int(s[1])
        if n_networks != s[0] or not 1 <= n_networks <= 10_000 or period != s[1] or \
                not 1 <= period <= 1_000:
            raise DataError("The stored SNN bank needs 1..10000 networks and a sample period "
                            f"of 1..1000 ms. Got {float(s[0])!r}, {float(s[1])!r}.")
        networks, maps = [], []
        for i in range(n_networks):
            prefix = f"network{i}/"
            net = Network.from_arrays({k[len(prefix):]: v for k, v in arrays.items()
                                       if k.startswith(prefix)})
            lv = stored_array(arrays, f"level_neurons{i}", kind="i", shape=(n_levels, None),
                              owner="SNN bank")
            if lv.size == 0 or lv.min() < 0 or lv.max() >= net.n_excitatory or \
                    np.unique(lv).size != lv.size:
                raise DataError(f"The stored SNN bank's level_neurons{i} must hold distinct "
                                f"excitatory neurons in [0, {net.n_excitatory}).")
            networks.append(net)
            maps.append(lv)
        return cls(networks=tuple(networks), level_neurons=tuple(maps), descriptor=descriptor,
                   sample_period_ms=period, stimulus_current=float(s[2]))


def train_snn_bank(
    levels: Sequence[np.ndarray],
    *,
    network: NetworkConfig = NetworkConfig(),
    stdp: STDPConfig = STDPConfig(),
    training: TrainingConfig = TrainingConfig(),
    quantize: QuantizeConfig = QuantizeConfig(),
    descriptor: DescriptorConfig = DescriptorConfig(),
    random_state: int = 0,
    n_jobs: int = 1,
) -> SNNBank:
    """Build and STDP-train one network per feature column of the quantised training events.

    Parameters
    ----------
    levels : sequence of int ndarray of shape (L_k, m)
        Quantised training events X̃_k (§IV-B), both classes.
    random_state : int
        Root seed; network i uses the i-th child of `SeedSequence(random_state)`.
    """
    if not levels:
        raise DataError("No training events to train the SNN bank on.")
    m = {np.asarray(q).shape[1] for q in levels}
    if len(m) != 1:
        raise DataError(f"Training levels must all have the same feature count. Got {sorted(m)}.")
    (n_features,) = m
    children = np.random.SeedSequence(random_state).spawn(n_features)
    networks, maps, orders, rngs, pools = [], [], [], [], []
    for i, child in enumerate(children):
        topo_seed, map_seed, order_seed = child.spawn(3)
        networks.append(build_network(network, np.random.default_rng(topo_seed)))
        maps.append(level_neuron_map(quantize.n_levels, quantize.neurons_per_level,
                                     network.n_excitatory, rng=np.random.default_rng(map_seed)))
        rng = np.random.default_rng(order_seed)
        orders.append(presentation_order(len(levels), training.n_presentations, rng))
        rngs.append(rng)  # draws background noise when the training config asks for it
        pools.append([np.asarray(q)[:, i] for q in levels])
    trained = train_networks(
        networks, pools, maps, orders, stdp_config=stdp, training_config=training, rngs=rngs,
        n_jobs=n_jobs, stimulus_current=quantize.stimulus_current,
        sample_period_ms=quantize.sample_period_ms,
    )
    return SNNBank(networks=tuple(trained), level_neurons=tuple(maps), descriptor=descriptor,
                   sample_period_ms=quantize.sample_period_ms,
                   stimulus_current=quantize.stimulus_current)


def fit_snn_front_end(
    events: list[np.ndarray],
    labels: np.ndarray,
    config: CTTMConfig,
    *,
    channel_names: Sequence[str] | None = None,
    random_state: int = 0,
    n_jobs: int = 1,
    report: Callable[[str, int, int], None] | None = None,
) -> tuple[FeatureExtractor, PercentileQuantizer, SNNBank]:
    """Fit CTTM's front end on training events: features, quantiser and STDP-trained bank.

    CTTM and SNN-PNG both call this, so for the same training events, config and
    `random_state` they hold the same networks (§V-C: SNN-PNG uses CTTM's networks).

    Parameters
    ----------
    events : list of ndarray of shape (L_k, M)
        Validated full training events X_k (§III).
    labels : ndarray of shape (K,)
        1 = give, 0 = keep (the χ² feature selection uses them).
    config : CTTMConfig

    Returns
    -------
    (FeatureExtractor, PercentileQuantizer, SNNBank)
    """
    def stage(name: str, done: int) -> None:
        if report is not None:
            report(name, done, 1)

    stage("features", 0)
    extractor = FeatureExtractor(config.preprocess, config.features, channel_names)
    extractor.fit(events, labels)
    features = extractor.transform(events)
    quantizer = PercentileQuantizer.from_config(
        config.quantize, feature_names=list(extractor.selected_names_))
    quantizer.fit(features)
    stage("features", 1)
    stage("STDP", 0)
    bank = train_snn_bank(
        quantizer.transform(features), network=config.network, stdp=config.stdp,
        training=config.training, quantize=config.quantize, descriptor=config.descriptor,
        random_state=random_state, n_jobs=n_jobs,
    )
    stage("STDP", 1)
    return extractor, quantizer, bank


def restore_snn_front_end(
    arrays: Any, config: CTTMConfig, channel_names: Sequence[str] | None,
) -> tuple[FeatureExtractor, PercentileQuantizer, SNNBank]:
    """The counterpart of `fit_snn_front_end` for a model file: rebuild the fitted
    extractor, quantiser and SNN bank from their stored arrays (``extractor/``,
    ``quantizer/``, ``bank/``), each checked by its own `from_arrays`, and check that the
    three agree on the number of encodings m and the bank on the config's input clock.
    CTTM, SNN-PNG and CTTM+ call this."""
    from cttm.models._state import sub_arrays

    ex = FeatureExtractor.from_arrays(
        sub_arrays(arrays, "extractor/"), preprocess=config.preprocess,
        features=config.features, channel_names=channel_names)
    qu_params = PercentileQuantizer.from_config(
        config.quantize, feature_names=ex.selected_names_).get_params()
    qu = PercentileQuantizer.from_arrays(sub_arrays(arrays, "quantizer/"), **qu_params)
    bank = SNNBank.from_arrays(sub_arrays(arrays, "bank/"), descriptor=config.descriptor,
                               n_levels=config.quantize.n_levels)
    m = len(ex.selected_names_)
    if qu.n_features_in_ != m or bank.n_features != m:
        raise DataError(f"The stored extractor selects {m} encodings but the quantiser has "
                        f"{qu.n_features_in_} and the SNN bank {bank.n_features}.")
    if (bank.sample_period_ms, bank.stimulus_current) != (
            config.quantize.sample_period_ms, config.quantize.stimulus_current):
        raise DataError("The stored SNN bank's sample period or stimulus current differs "
                        "from its config.")
    return ex, qu, bank


def resolve_config(config: Any) -> CTTMConfig:
    """An estimator's `config` parameter: None is the paper's `CTTMConfig()`; anything but
    a CTTMConfig is a ConfigError. CTTM, CTTM+, SNN-PNG and SNN-strings read it so."""
    cfg = config if config is not None else CTTMConfig()
    if not isinstance(cfg, CTTMConfig):
        raise ConfigError(f"The 'config' parameter must be a CTTMConfig. Got {cfg!r}.")
    return cfg


def prefix_levels(extractor: FeatureExtractor, quantizer: PercentileQuantizer,
                  X: list[np.ndarray], taus: np.ndarray) -> list[list[np.ndarray]]:
    """Quantised τ-prefixes of each event, each encoded from its own samples only (the
    one prefix rule, `FeatureExtractor.transform_prefixes`): [event][τ] arrays (n_τ, m)."""
    per_tau = [quantizer.transform(features)
               for features in extractor.transform_prefixes(X, taus)]
    return [[per_tau[t][e] for t in range(len(taus))] for e in range(len(X))]


@dataclass(frozen=True, eq=False)
class SpikingFrontEnd:
    """A fitted feature extractor, quantiser and STDP-trained bank (one network per encoding)."""

    extractor: FeatureExtractor
    quantizer: PercentileQuantizer
    bank: SNNBank

    @property
    def n_features(self) -> int:
        return self.bank.n_features

    def prefix_levels(self, X: list[np.ndarray], taus: np.ndarray) -> list[list[np.ndarray]]:
        """Quantised τ-prefixes, each encoded from its own samples only: [event][τ] (n_τ, m)."""
        return prefix_levels(self.extractor, self.quantizer, X, taus)

    # -- stored state (model files) ------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The three components' arrays under ``extractor/``, ``quantizer/``, ``bank/``."""
        from cttm.models._state import prefixed

        return {**prefixed("extractor/", self.extractor.to_arrays()),
                **prefixed("quantizer/", self.quantizer.to_arrays()),
                **prefixed("bank/", self.bank.to_arrays())}

    @classmethod
    def from_arrays(cls, arrays: Any, config: CTTMConfig,
                    channel_names: Sequence[str] | None) -> SpikingFrontEnd:
        """The front end stored by `to_arrays` (`restore_snn_front_end` checks every part);
        `config` is the one it was fitted with (``features.n_selected`` = the bank's m)."""
        extractor, quantizer, bank = restore_snn_front_end(arrays, config, channel_names)
        return cls(extractor=extractor, quantizer=quantizer, bank=bank)


def prefix_lookahead(config: CTTMConfig) -> int:
    """Samples after a sample before its levels are final: the filters' reach after it
    (2 with centred filters, 0 with ``filter_alignment="causal"``)."""
    feat = config.features
    return max(filter_reach(f, alignment=feat.filter_alignment)[1] for f in feat.filters)


def checked_sample(sample: Any, n_channels: int) -> np.ndarray:
    """One streamed sample as a (1, M) float row (DataError unless it has M values)."""
    x = np.array(sample, dtype=np.float64).reshape(1, -1)
    if x.shape[1] != n_channels:
        raise DataError(f"A sample has {x.shape[1]} channels but the model was fitted on "
                        f"{n_channels}.")
    return x


class SpikingPrefix:
    """The networks' responses to a growing event prefix, extended without re-simulating.

    What the streaming states of the spiking models share (`cttm.models.cttm.
    CTTMPrefixState`, `cttm.models.cttm_plus.CTTMPlusPrefixState`). `update(prefix)`
    encodes the samples held with the fitted extractor and quantiser (n ≤ the streaming
    model's cap), as a cut prefix is encoded offline. The front end is causal
    (docs/methods.md §2): a sample's levels are final once `lookahead` later samples have
    arrived; each network keeps its state after the final samples
    (`cttm.snn.simulate.advance_response`), and `branches` are copies of it run through the
    samples not yet final and the silent tail (docs/methods.md §6), so each is the response
    to the prefix, spike for spike, and its cost does not grow with the prefix in the
    simulator. The levels the networks took are checked against the new encoding at every
    update: a front end that changed one restarts the networks from rest (`n_restarts`).

    Parameters
    ----------
    extractor, quantizer, bank
        A fitted front end (`SpikingFrontEnd`'s parts).
    lookahead : int
        Samples after a sample before its levels are final.
    record_spikes : bool
        Keep the branches' spikes (`ResponseState.spikes`) for time-binned descriptors.

    Attributes
    ----------
    branches : list of ResponseState
        Network i's response to the prefix of the last `update` (empty before one).
    levels : ndarray of shape (n, m), int
        The prefix's levels at the last `update`.
    duration_ms : int
        The responses' T (the prefix's input and its tail, `response_durations_ms`).
    n_samples, n_restarts : int
    """

    def __init__(self, extractor: FeatureExtractor, quantizer: PercentileQuantizer,
                 bank: SNNBank, lookahead: int, *, record_spikes: bool = False) -> None:
        self.extractor, self.quantizer, self.bank = extractor, quantizer, bank
        self.lookahead = int(lookahead)
        self.record_spikes = bool(record_spikes)
        self.n_restarts = 0
        self._trunks: list[ResponseState] | None = None
        self.branches: list[ResponseState] = []
        self.clear()

    def _restart(self) -> None:
        """The networks back at rest, in the memory they had (a state holds about 1 MB)."""
        bank = self.bank
        old = self._trunks
        self._trunks = [
            start_response(net, bank.level_neurons[i], stimulus_current=bank.stimulus_current,
                           sample_period_ms=bank.sample_period_ms,
                           into=None if old is None else old[i],
                           record_spikes=self.record_spikes)
            for i, net in enumerate(bank.networks)]
        if old is None:  # where each prediction's tail runs, reused from then on
            self._scratch = [start_response(t.network, t.level_neurons,
                                            stimulus_current=t.stimulus_current,
                                            sample_period_ms=t.sample_period_ms)
                             for t in self._trunks]
        self._final = np.zeros((0, bank.n_features), dtype=np.int64)  # levels they took

    def clear(self) -> None:
        """An empty prefix again (the networks at rest; the memory is kept)."""
        self._restart()
        self.levels = np.zeros((0, self.bank.n_features), dtype=np.int64)
        self.duration_ms = 0
        self.n_samples = 0
        self.branches = []

    def update(self, prefix: np.ndarray) -> None:
        """The responses to `prefix` (n, M): the samples held, in the model's channels;
        each update's prefix continues the previous one (or `clear` comes first)."""
        levels = self.quantizer.transform(self.extractor.transform([prefix]))[0]
        n = levels.shape[0]
        done = self._final.shape[0]
        if not np.array_equal(levels[:done], self._final):
            self.n_restarts += 1
            self._restart()
            done = 0
        final = max(done, n - self.lookahead)
        if final > done:
            assert self._trunks is not None
            self._trunks = advance_responses(self._trunks, levels[done:final],
                                             into=self._trunks)
            self._final = levels[:final].copy()
        desc = self.bank.descriptor
        duration = int(response_durations_ms(
            np.array([n]), tail_ms=desc.tail_ms, duration_ms=desc.fixed_duration_ms,
            sample_period_ms=self.bank.sample_period_ms)[0])
        silent = duration - n * self.bank.sample_period_ms
        assert self._trunks is not None
        self._scratch = advance_responses(self._trunks, levels[final:], silent_ms=silent,
                                          into=self._scratch)
        self.branches = self._scratch
        self.levels = levels
        self.duration_ms = duration
        self.n_samples = n

    def counts(self) -> np.ndarray:
        """Spikes of each neuron of each network in the prefix's response, (m, N)."""
        return np.stack([b.counts for b in self.branches])
