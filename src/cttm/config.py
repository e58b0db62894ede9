"""Frozen, keyword-only configuration records for every stage, with cited defaults.

Each default carries its source in the field's metadata (``source``): a paper section
("§IV-A"), or "not in paper: <where it comes from>" (spnet = Izhikevich's 2006
polychronization code; docs/methods.md = the project's method notes). `CTTMConfig` composes the
stages; every config round-trips through TOML (`to_toml` / `from_toml`) so that a result
file records exactly what ran.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field, fields
from typing import Any, TypeVar, get_type_hints

from cttm.exceptions import ConfigError

__all__ = [
    "NeuronParams",
    "REGULAR_SPIKING",
    "LOW_THRESHOLD_SPIKING",
    "FILTER_NAMES",
    "PreprocessConfig",
    "FeatureConfig",
    "QuantizeConfig",
    "NetworkConfig",
    "STDPConfig",
    "TrainingConfig",
    "DescriptorConfig",
    "PolychronyConfig",
    "EvaluationConfig",
    "CTTMConfig",
    "PAPER_TAUS",
    "MAX_EVENT_SAMPLES",
    "TIME_TOLERANCE_S",
    "config_to_dict",
    "config_from_dict",
    "to_toml",
    "from_toml",
]

T = TypeVar("T")


def cited(default: Any, source: str) -> Any:
    """A dataclass field with a default and the source of that default."""
    if isinstance(default, list | dict | set):
        raise TypeError("use tuples for sequence defaults so configs stay immutable")
    return field(default=default, metadata={"source": source})


@dataclass(frozen=True, kw_only=True)
class NeuronParams:
    """Izhikevich (2003) neuron parameters (a, b, c, d) — eq. (1)-(2) of §IV-A."""

    a: float
    b: float
    c: float
    d: float


REGULAR_SPIKING = NeuronParams(a=0.02, b=0.2, c=-65.0, d=8.0)  # §IV-A, Izhikevich 2004
LOW_THRESHOLD_SPIKING = NeuronParams(a=0.02, b=0.25, c=-65.0, d=2.0)  # §IV-A, Izhikevich 2004

FILTER_NAMES = ("identity", "sobel", "canny", "log", "gabor1", "gabor2")
PAPER_TAUS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
# Events are shorter than 40 samples (< 2 s at 20 Hz, §III); longer events keep their first
# MAX_EVENT_SAMPLES samples (docs/methods.md §1).
MAX_EVENT_SAMPLES = 39
# Times within this many seconds are the same time (annotations against sample instants).
TIME_TOLERANCE_S = 1e-6


@dataclass(frozen=True, kw_only=True)
class PreprocessConfig:
    """Smoothing and normalisation of raw channels (§V-B)."""

    ewma_weight: float = cited(0.2, "§V-B: EWMA with an empirical weight of 0.2")
    standardize: bool = cited(True, "§V-B: zero mean, unit variance per channel")

    def __post_init__(self) -> None:
        if not 0.0 < self.ewma_weight <= 1.0:
            raise ConfigError(
                f"The 'ewma_weight' parameter must be in the range (0, 1]. Got {self.ewma_weight}."
            )


@dataclass(frozen=True, kw_only=True)
class FeatureConfig:
    """Filter bank and χ² feature selection (§V-B, Morency 2008)."""

    filters: tuple[str, ...] = cited(FILTER_NAMES, "§V-B: 6-filter bank")
    n_selected: int = cited(10, "§V-B: m = 10")
    binning: str = cited("kmeans", "not in paper: docs/methods.md §2, 2-means binarisation")
    fixed_features: tuple[str, ...] | None = cited(None, "not in paper: option")
    filter_alignment: str = cited("centred", "not in paper: docs/methods.md §2")

    def __post_init__(self) -> None:
        unknown = [f for f in self.filters if f not in FILTER_NAMES]
        if unknown:
            raise ConfigError(f"Unknown filter(s) {unknown}; known filters are {FILTER_NAMES}.")
        if self.binning not in ("kmeans", "quantile"):
            raise ConfigError(
                f"The 'binning' parameter must be 'kmeans' or 'quantile'. Got {self.binning!r}."
            )
        if self.filter_alignment not in ("centred", "causal"):
            raise ConfigError(
                "The 'filter_alignment' parameter must be 'centred' or 'causal'. "
                f"Got {self.filter_alignment!r}."
            )
        if self.n_selected < 1:
            raise ConfigError(f"The 'n_selected' parameter must be >= 1. Got {self.n_selected}.")


@dataclass(frozen=True, kw_only=True)
class QuantizeConfig:
    """Percentile quantiser and level → neuron map (§IV-B)."""

    n_levels: int = cited(40, "§IV-B: V = 40")
    low_percentile: float = cited(1.0, "§IV-B: r_1 fence")
    high_percentile: float = cited(99.0, "§IV-B: r_99 fence")
    neurons_per_level: int = cited(5, "§IV-B: 5 excitatory neurons per level")
    sample_period_ms: int = cited(5, "§IV-B: 5 neurons stimulated one by one at 1 ms")
    stimulus_current: float = cited(20.0, "§IV-A: I = 20 when stimulated")
    constant_feature: str = cited("error", "not in paper: docs/methods.md §3")

    def __post_init__(self) -> None:
        if not 0.0 <= self.low_percentile < self.high_percentile <= 100.0:
            raise ConfigError(
                "Percentile fences must satisfy 0 <= low < high <= 100. "
                f"Got low={self.low_percentile}, high={self.high_percentile}."
            )
        if self.constant_feature not in ("error", "middle"):
            raise ConfigError(
                "The 'constant_feature' parameter must be 'error' or 'middle'. "
                f"Got {self.constant_feature!r}."
            )


@dataclass(frozen=True, kw_only=True)
class NetworkConfig:
    """Topology and neurons of one CTTM network (§IV-A; spnet)."""

    n_excitatory: int = cited(200, "§IV-A: 200 excitatory neurons")
    n_inhibitory: int = cited(50, "§IV-A: 50 inhibitory neurons")
    n_synapses: int = cited(25, "§IV-A: 25 post-synapses per neuron")
    min_delay_ms: int = cited(1, "§IV-A: delays in [1, 20] ms")
    max_delay_ms: int = cited(20, "§IV-A: delays in [1, 20] ms")
    w_excitatory: float = cited(6.0, "§IV-A: +6 initial excitatory weight")
    w_inhibitory: float = cited(-5.0, "§IV-A: -5 inhibitory weight")
    w_max: float = cited(10.0, "§IV-A: maximum weight 10")
    excitatory: NeuronParams = cited(REGULAR_SPIKING, "§IV-A: RS excitatory neurons")
    inhibitory: NeuronParams = cited(LOW_THRESHOLD_SPIKING, "§IV-A: LTS inhibitory neurons")
    inhibitory_targets: str = cited("excitatory", "not in paper: spnet")
    v_init: float = cited(-65.0, "not in paper: spnet, v = -65, u = b·v")

    @property
    def n_neurons(self) -> int:
        return self.n_excitatory + self.n_inhibitory

    def __post_init__(self) -> None:
        if self.inhibitory_targets not in ("excitatory", "any"):
            raise ConfigError(
                "The 'inhibitory_targets' parameter must be 'excitatory' or 'any'. "
                f"Got {self.inhibitory_targets!r}."
            )
        if not 1 <= self.min_delay_ms <= self.max_delay_ms:
            raise ConfigError(
                "Delays must satisfy 1 <= min_delay_ms <= max_delay_ms. "
                f"Got {self.min_delay_ms}, {self.max_delay_ms}."
            )
        limit = self.n_excitatory if self.inhibitory_targets == "excitatory" else self.n_neurons
        if self.n_synapses > limit - 1:
            raise ConfigError(
                f"n_synapses={self.n_synapses} distinct targets cannot be drawn from "
                f"{limit - 1} candidate neurons."
            )


@dataclass(frozen=True, kw_only=True)
class STDPConfig:
    """Spike-timing-dependent plasticity (§IV-C.1; spnet semantics)."""

    pre_trace: float = cited(0.1, "not in paper: spnet LTP amplitude")
    post_trace: float = cited(0.12, "not in paper: spnet LTD amplitude (1.2 × 0.1)")
    trace_decay: float = cited(0.95, "not in paper: spnet, τ = 20 ms")
    update_interval_ms: int = cited(1000, "not in paper: spnet, weights updated each second")
    weight_bias: float = cited(0.01, "not in paper: spnet, s += 0.01 + sd")
    derivative_decay: float = cited(0.9, "not in paper: spnet, sd *= 0.9")


@dataclass(frozen=True, kw_only=True)
class TrainingConfig:
    """Unsupervised STDP training schedule (§IV-C.1)."""

    n_presentations: int = cited(1000, "§IV-C.1: 1000 training inputs")
    presentation_ms: int = cited(250, "§IV-C.1: 250 ms per input")
    background_noise: bool = cited(False, "not in paper: docs/methods.md §4 option")
    noise_current: float = cited(20.0, "not in paper: spnet, one random neuron at I = 20")


@dataclass(frozen=True, kw_only=True)
class DescriptorConfig:
    """Response simulation and the NHNF descriptor (§IV-C.2, §IV-C.3)."""

    n_bins: int = cited(50, "§V-C: B = 50")
    tail_ms: int = cited(50, "§IV-C.1: 50 ms without input")
    fixed_duration_ms: int | None = cited(None, "not in paper: docs/methods.md §6, T = 5n + 50")


@dataclass(frozen=True, kw_only=True)
class PolychronyConfig:
    """Polychronous-group search and activation (SNN-PNG, §V-C; Izhikevich 2006).

    The search follows Izhikevich's published polychron.m / polygroup.m (revised 2008);
    docs/methods.md §8 says where it departs from them and why.
    """

    weight_fraction: float = cited(
        0.95, "Izhikevich 2006, polychron.m: strong synapse s > 0.95·s_max (9.5 of 10)")
    anchor_width: int = cited(3, "Izhikevich 2006, polychron.m: anchor_width = 3")
    min_path_length: int = cited(
        3, "not in paper: docs/methods.md §8; polychron.m's 7 (1000 neurons) finds no group "
        "in CTTM's 250-neuron networks, whose cascades end by path 6")
    max_group_ms: int = cited(100, "Izhikevich 2006, polychron.m: T = 100 ms")
    psp_window_ms: int = cited(
        10, "Izhikevich 2006, polygroup.m: a link is a PSP arriving in the last 10 ms")
    min_anchor_links: int = cited(2, "Izhikevich 2006, polychron.m: every anchor useful >= 2")
    prune_weak_excitatory: bool = cited(
        True, "Izhikevich 2006, polychron.m (2008 revision): weak E->E synapses set to 0")
    jitter_ms: int = cited(1, "Izhikevich 2006: time-locked with millisecond precision")
    min_activation: float = cited(
        0.5, "not in paper: docs/methods.md §8, half of a group's firings reproduced")

    def __post_init__(self) -> None:
        if not 0.0 < self.weight_fraction <= 1.0:
            raise ConfigError("The 'weight_fraction' parameter must be in (0, 1]. "
                              f"Got {self.weight_fraction!r}.")
        for name, low in (("anchor_width", 1), ("min_path_length", 1), ("max_group_ms", 1),
                          ("psp_window_ms", 1), ("min_anchor_links", 0), ("jitter_ms", 0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ConfigError(f"The '{name}' parameter must be an int >= {low}. "
                                  f"Got {value!r}.")
        if not 0.0 < self.min_activation <= 1.0:
            raise ConfigError("The 'min_activation' parameter must be in (0, 1]. "
                              f"Got {self.min_activation!r}.")


@dataclass(frozen=True, kw_only=True)
class EvaluationConfig:
    """Classifier and leave-one-subject-out protocol (§V-C).

    The observation fractions τ are an argument of each run and a parameter of each
    estimator (`taus`), and the SVM grid a parameter (`grid`; the paper's 11 × 10 grid is
    `cttm.models.svm.PAPER_GRID`); results.json records the values that ran.
    """

    inner_folds: int = cited(5, "§V-C: 5-fold within-group grid search")
    per_tau_classifier: bool = cited(True, "not in paper: docs/methods.md §7, one SVM per τ")
    fusion: str = cited("concatenate", "§IV-B / docs/methods.md §6: concatenation")

    def __post_init__(self) -> None:
        if self.fusion not in ("concatenate", "average"):
            raise ConfigError(
                f"The 'fusion' parameter must be 'concatenate' or 'average'. Got {self.fusion!r}."
            )


@dataclass(frozen=True, kw_only=True)
class CTTMConfig:
    """Every stage of the Cognitive Turn-taking Model, composed."""

    preprocess: PreprocessConfig = field(default_factory=PreprocessConfig)
    features: FeatureConfig = field(default_factory=FeatureConfig)
    quantize: QuantizeConfig = field(default_factory=QuantizeConfig)
    network: NetworkConfig = field(default_factory=NetworkConfig)
    stdp: STDPConfig = field(default_factory=STDPConfig)
    training: TrainingConfig = field(default_factory=TrainingConfig)
    descriptor: DescriptorConfig = field(default_factory=DescriptorConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)


def config_to_dict(cfg: Any) -> dict[str, Any]:
    """A config as a plain dict (tuples become lists, nested records nested dicts)."""

    def convert(value: Any) -> Any:
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            return {f.name: convert(getattr(value, f.name)) for f in fields(value)}
        if isinstance(value, tuple):
            return [convert(v) for v in value]
        return value

    return convert(cfg)


def config_from_dict(cls: type[T], data: dict[str, Any]) -> T:
    """Build config `cls` from a dict made by `config_to_dict`; unknown keys are errors."""
    if not isinstance(data, dict):
        raise ConfigError(f"{cls.__name__} must be given a table of values. Got {data!r}.")
    hints = get_type_hints(cls)
    known = {f.name for f in fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(
            f"Unknown key(s) {unknown} for {cls.__name__}; known keys are {sorted(known)}."
        )
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        hint = hints[name]
        target = hint if isinstance(hint, type) else None
        if target is not None and dataclasses.is_dataclass(target):
            kwargs[name] = config_from_dict(target, value)
        elif isinstance(value, list):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    return cls(**kwargs)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise ConfigError(f"Cannot write {value!r} to TOML.")


def to_toml(cfg: Any) -> str:
    """Serialise a config to TOML text (None-valued fields are omitted: None is the default).

    Written by hand because the standard library reads TOML but does not write it, and
    configs hold only scalars, lists and nested tables.
    """

    def emit(table: dict[str, Any], prefix: str, lines: list[str]) -> None:
        scalars = {k: v for k, v in table.items() if not isinstance(v, dict) and v is not None}
        nested = {k: v for k, v in table.items() if isinstance(v, dict)}
        if prefix and (scalars or not nested):
            lines.append(f"[{prefix}]")
        for key, value in scalars.items():
            lines.append(f"{key} = {_toml_value(value)}")
        if scalars:
            lines.append("")
        for key, value in nested.items():
            emit(value, f"{prefix}.{key}" if prefix else key, lines)

    lines: list[str] = []
    emit(config_to_dict(cfg), "", lines)
    return "\n".join(lines).rstrip() + "\n"


def from_toml(cls: type[T], text: str) -> T:
    """Parse TOML text written by `to_toml` back into config `cls`."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"Invalid TOML configuration: {exc}") from None
    return config_from_dict(cls, data)
