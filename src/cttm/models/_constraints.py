"""Parameter constraints, declared once per estimator and checked by `fit` and by loading.

Each estimator class declares ``_parameter_constraints``: parameter name → `Constraint`, in
scikit-learn's style (``sklearn.base.BaseEstimator._parameter_constraints``), built with
`constraints` from the shared definitions below plus the class's own. `check_parameters`
checks a set of parameters against them: `fit` calls it on the estimator's own parameters
before anything runs, and `cttm.models.persist` on the parameters read from a model file
before the estimator is built. The bounds are wide around every sensible value and tight
enough that no value makes a fit or a prediction hang or allocate without end.

scikit-learn's own validator (``sklearn.utils._param_validation``) is private API and has
no notion of our configuration records, τ grids or SVM grids; these few predicates are
written here instead.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from cttm._validation import check_taus
from cttm.config import CTTMConfig, FeatureConfig, PolychronyConfig, PreprocessConfig
from cttm.exceptions import ConfigError, CTTMError
from cttm.models.svm import NEIGHBOURHOODS, SEARCHES

__all__ = ["Constraint", "check_parameters", "choice", "constraints", "int_in", "number_in",
           "check_config", "one_or_more", "record"]


@dataclasses.dataclass(frozen=True)
class Constraint:
    """A predicate on one parameter's value and the words that say what it accepts."""

    accepts: Callable[[Any], bool]
    text: str

    def __call__(self, value: Any) -> bool:
        return self.why_not(value) is None

    def why_not(self, value: Any) -> str | None:
        """None when `value` is accepted; else the reason (the check's own message where
        it raises one, e.g. `check_taus`'s)."""
        try:
            ok = bool(self.accepts(value))
        except CTTMError as exc:
            return str(exc)
        except (TypeError, ValueError):
            ok = False
        return None if ok else ""


def int_in(low: int, high: int, *, none: bool = False, also: tuple = ()) -> Constraint:
    """An integer in [low, high] (or one of `also`; or None when `none`)."""
    def check(v: Any) -> bool:
        if v is None:
            return none
        if v in also and not isinstance(v, bool):
            return True
        return isinstance(v, int | np.integer) and not isinstance(v, bool) and low <= v <= high
    extra = "".join(f" or {a}" for a in also) + (" or None" if none else "")
    return Constraint(check, f"an int in the range [{low}, {high}]{extra}")


def number_in(low: float, high: float, *, none: bool = False,
              open_low: bool = True) -> Constraint:
    """A finite number in (low, high] ([low, high] unless `open_low`), or None when `none`."""
    def check(v: Any) -> bool:
        if v is None:
            return none
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating) \
                or not math.isfinite(v):
            return False
        return (low < v if open_low else low <= v) and v <= high
    bracket = "(" if open_low else "["
    return Constraint(check, f"a float in the range {bracket}{low:g}, {high:g}]"
                             + (" or None" if none else ""))


def choice(*options: Any) -> Constraint:
    """One of `options` (strings compared by value, None/True/False by identity)."""
    def check(v: Any) -> bool:
        return any(v is o or (isinstance(v, str) and isinstance(o, str) and v == o)
                   for o in options)
    return Constraint(check, "one of " + ", ".join(repr(o) for o in options))


def one_or_more(inner: Constraint) -> Constraint:
    """A value `inner` accepts, or a non-empty sequence (at most 100) of such values."""
    def check(v: Any) -> bool:
        if isinstance(v, tuple | list):
            return 0 < len(v) <= 100 and all(inner(x) for x in v)
        return inner(v)
    return Constraint(check, f"{inner.text}, or a list of such values")


def record(kind: type) -> Constraint:
    """None or a configuration record of type `kind`."""
    return Constraint(lambda v: v is None or type(v) is kind, f"a {kind.__name__} (or None)")


def _names(v: Any) -> bool:
    return v is None or (isinstance(v, tuple | list) and 0 < len(v) <= 100_000 and all(
        isinstance(n, str) for n in v) and len(set(v)) == len(v))


def _grid(v: Any) -> bool:
    if isinstance(v, str):
        return v in ("small", "paper")
    return (isinstance(v, tuple | list) and len(v) == 2 and all(
        isinstance(g, tuple | list) and 0 < len(g) <= 100 and all(
            isinstance(e, int) and not isinstance(e, bool) and -60 <= e <= 60 for e in g)
        for g in v))


def _taus(v: Any) -> bool:
    check_taus(v)
    return len(tuple(v)) <= 1_000


def _random_state(v: Any) -> bool:
    # A model file can only hold an int or None; a fit also takes scikit-learn's generators.
    return int_in(0, 2**32 - 1, none=True)(v) or isinstance(
        v, np.random.RandomState | np.random.Generator)


# The constraints of parameters that mean the same in every estimator that has them.
SHARED: dict[str, Constraint] = {
    "config": record(CTTMConfig),
    "preprocess": record(PreprocessConfig),
    "features": record(FeatureConfig),
    "polychrony": record(PolychronyConfig),
    "taus": Constraint(_taus, "a sequence of at most 1000 increasing τ in (0, 1]"),
    "grid": Constraint(_grid, "'small', 'paper' or two lists of log2 exponents in "
                              "[-60, 60]"),
    "channel_names": Constraint(_names, "None or distinct channel names"),
    "sample_rate_hz": number_in(0.0, 1e6, none=True),
    "random_state": Constraint(_random_state, "None, an integer in [0, 2**32 - 1] or a "
                                              "NumPy random generator"),
    "n_jobs": int_in(1, 1024, also=(-1,)),
    "n_templates": int_in(1, 100_000),
    "n_neighbors": int_in(1, 100_000),
    "n_features": int_in(1, 10_000, none=True),
    "inner_folds": int_in(2, 1_000, none=True),
    "per_tau": choice(None, True, False),
    "search": choice(*SEARCHES),
    "neighbourhood": Constraint(lambda v: type(v) is int and v in NEIGHBOURHOODS,
                                "one of " + ", ".join(map(str, NEIGHBOURHOODS))),
}


def constraints(*shared: str, **own: Constraint) -> dict[str, Constraint]:
    """A class's ``_parameter_constraints``: the named shared ones plus its own."""
    unknown = [name for name in shared if name not in SHARED]
    if unknown:  # pragma: no cover - a programming error in an estimator module
        raise KeyError(f"no shared constraint for {unknown}")
    return {**{name: SHARED[name] for name in shared}, **own}


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def check_parameters(cls: type, params: Mapping[str, Any], *, exact: bool = False) -> None:
    """ConfigError unless every parameter in `params` meets `cls._parameter_constraints`.

    `exact` also requires `params` to name exactly the constrained parameters (a model
    file must store every parameter and no other). Configuration records are checked field
    by field (`cttm.config` types and `CONFIG_BOUNDS`).
    """
    declared: dict[str, Constraint] = getattr(cls, "_parameter_constraints", None) or {}
    name_of = cls.__name__
    if exact and set(params) != set(declared):
        raise ConfigError(f"the parameters {sorted(params)} are not those of {name_of} "
                          f"({sorted(declared)})")
    for name, value in params.items():
        constraint = declared.get(name)
        if constraint is None:
            raise ConfigError(f"{name_of} has no parameter {name!r}.")
        reason = constraint.why_not(value)
        if reason:
            raise ConfigError(reason)
        if reason is not None:
            raise ConfigError(f"The {name!r} parameter must be {constraint.text}. Got "
                              f"{_short(value)} ({name_of}).")
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            try:
                check_config(value, name)
            except ValueError as exc:
                raise ConfigError(f"The {name!r} parameter of {name_of}: {exc}.") from None


# Bounds on configuration values: wide around the paper's values, tight enough that no
# value makes a fit or a prediction hang or allocate without end (e.g. tail_ms = 1e7).
CONFIG_BOUNDS: dict[str, tuple[float, float]] = {
    "features.n_selected": (1, 10_000),
    "quantize.n_levels": (2, 10_000),
    "quantize.neurons_per_level": (1, 10_000),
    "quantize.sample_period_ms": (1, 1_000),
    "network.n_excitatory": (1, 100_000),
    "network.n_inhibitory": (0, 100_000),
    "network.n_synapses": (1, 10_000),
    "network.max_delay_ms": (1, 1_000),
    "training.n_presentations": (1, 10_000_000),
    "training.presentation_ms": (1, 100_000),
    "descriptor.n_bins": (1, 10_000),
    "descriptor.tail_ms": (0, 1_000),
    "descriptor.fixed_duration_ms": (1, 100_000),
    "evaluation.inner_folds": (2, 1_000),
    "stdp.update_interval_ms": (1, 1_000_000),
    "polychrony.anchor_width": (1, 16),
    "polychrony.min_path_length": (1, 10_000),
    "polychrony.max_group_ms": (1, 10_000),
    "polychrony.psp_window_ms": (1, 1_000),
    "polychrony.min_anchor_links": (0, 10_000),
    "polychrony.jitter_ms": (0, 1_000),
}
_DEFAULT_BOUND = 1e9


def check_config(cfg: Any, where: str, default: Any = None) -> None:
    """Every field of a config (nested) has its default's type and lies in its bounds."""
    default = type(cfg)() if default is None else default
    for f in dataclasses.fields(cfg):
        value, ref = getattr(cfg, f.name), getattr(default, f.name)
        key = f"{where}.{f.name}" if where else f.name
        if dataclasses.is_dataclass(ref):
            if type(value) is not type(ref):
                raise ValueError(f"{key} must be a {type(ref).__name__} table")
            check_config(value, key, ref)
            continue
        if value is None:
            if ref is not None:
                raise ValueError(f"{key} must not be empty")
            continue
        if isinstance(ref, bool) or isinstance(value, bool):
            if not isinstance(value, bool) or not (ref is None or isinstance(ref, bool)):
                raise ValueError(f"{key} = {_short(value)} has the wrong type")
            continue
        if isinstance(ref, str) or isinstance(value, str):
            if not isinstance(value, str) or not (ref is None or isinstance(ref, str)):
                raise ValueError(f"{key} = {_short(value)} has the wrong type")
            continue
        if isinstance(ref, tuple) or isinstance(value, tuple):
            if not isinstance(value, tuple) or len(value) > 10_000:
                raise ValueError(f"{key} must be a list")
            for v in value:
                if isinstance(v, float) and not math.isfinite(v):
                    raise ValueError(f"{key} holds a non-finite value")
            continue
        if not isinstance(value, int | float) or (isinstance(ref, int) and not isinstance(
                value, int)):
            raise ValueError(f"{key} = {value!r} must be "
                             f"{'an integer' if isinstance(ref, int) else 'a number'}")
        low, high = CONFIG_BOUNDS.get(_suffix(key), (-_DEFAULT_BOUND, _DEFAULT_BOUND))
        if not (math.isfinite(value) and low <= value <= high):
            raise ValueError(f"{key} = {value!r} is outside [{low:g}, {high:g}]")


def _suffix(key: str) -> str:
    """'params.config.descriptor.tail_ms' → 'descriptor.tail_ms' (the table's key)."""
    parts = key.split(".")
    return ".".join(parts[-2:])
