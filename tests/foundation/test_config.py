"""Configs carry the paper's numbers, cite a source for every default and round-trip TOML."""

import dataclasses

import pytest

from cttm.config import (
    LOW_THRESHOLD_SPIKING,
    PAPER_TAUS,
    REGULAR_SPIKING,
    CTTMConfig,
    EvaluationConfig,
    NetworkConfig,
    QuantizeConfig,
    from_toml,
    to_toml,
)
from cttm.exceptions import ConfigError
from cttm.models.svm import PAPER_GRID


def test_defaults_are_the_papers_numbers():
    cfg = CTTMConfig()
    assert cfg.preprocess.ewma_weight == 0.2
    assert cfg.features.n_selected == 10 and len(cfg.features.filters) == 6
    assert cfg.quantize.n_levels == 40 and cfg.quantize.neurons_per_level == 5
    assert (cfg.quantize.low_percentile, cfg.quantize.high_percentile) == (1.0, 99.0)
    net = cfg.network
    assert (net.n_excitatory, net.n_inhibitory, net.n_synapses) == (200, 50, 25)
    assert (net.min_delay_ms, net.max_delay_ms) == (1, 20)
    assert (net.w_excitatory, net.w_inhibitory, net.w_max) == (6.0, -5.0, 10.0)
    assert (REGULAR_SPIKING.a, REGULAR_SPIKING.b, REGULAR_SPIKING.c, REGULAR_SPIKING.d) == (
        0.02, 0.2, -65.0, 8.0)
    assert (LOW_THRESHOLD_SPIKING.b, LOW_THRESHOLD_SPIKING.d) == (0.25, 2.0)
    assert cfg.training.n_presentations * cfg.training.presentation_ms == 250_000
    assert cfg.descriptor.n_bins == 50
    ev = cfg.evaluation
    assert PAPER_TAUS == (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
    c_exponents, gamma_exponents = PAPER_GRID  # §V-C: C ∈ 2^{-5,…,15}, γ ∈ 2^{-15,…,3}
    assert c_exponents == tuple(range(-5, 16, 2)) and gamma_exponents == tuple(range(-15, 4, 2))
    assert ev.inner_folds == 5


def test_every_stage_default_cites_its_source():
    for stage in dataclasses.fields(CTTMConfig):
        for f in dataclasses.fields(stage.type if isinstance(stage.type, type)
                                    else type(getattr(CTTMConfig(), stage.name))):
            source = f.metadata.get("source", "")
            assert source.startswith("§") or source.startswith("not in paper"), (stage.name,
                                                                                f.name)


def test_toml_round_trip_of_changed_values():
    cfg = CTTMConfig(network=NetworkConfig(inhibitory_targets="any", n_synapses=20),
                     evaluation=EvaluationConfig(inner_folds=3, fusion="average"))
    text = to_toml(cfg)
    assert 'inhibitory_targets = "any"' in text
    assert from_toml(CTTMConfig, text) == cfg


def test_invalid_values_and_unknown_keys_are_clear_errors():
    with pytest.raises(ConfigError, match="'constant_feature' parameter must be 'error' or"):
        QuantizeConfig(constant_feature="zero")
    with pytest.raises(ConfigError, match=r"Unknown key\(s\) \['n_neuron'\] for NetworkConfig"):
        from_toml(CTTMConfig, "[network]\nn_neuron = 3\n")
    with pytest.raises(ConfigError, match="'fusion' parameter must be"):
        EvaluationConfig(fusion="max")
    # fields that nothing reads are gone, so a TOML naming them is refused, not ignored
    with pytest.raises(ConfigError, match=r"Unknown key\(s\) \['taus'\] for EvaluationConfig"):
        from_toml(CTTMConfig, "[evaluation]\ntaus = [0.5, 1.0]\n")
