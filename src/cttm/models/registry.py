"""The one list of methods: name → estimator class, what it is, where it can go.

Every place that needs the methods reads this table: `cttm evaluate --methods` and
`cttm train --method` (choices and help), `cttm demo` (which methods it runs), the
experiment runner (`make_estimator`), model files (which classes can be saved, under which
name) and the streaming models. A new method is one row here.

Rows name their estimator by import path and the class is imported only when asked for,
so reading the table imports no estimator (and no optional dependency). The anchors' rows
point into `cttm.anchors`, a later layer: the table names them so that every list of
methods agrees, but `cttm.models` never imports them (`estimator_class` does, at call time,
for the caller that asked).
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from cttm.exceptions import ConfigError

__all__ = ["MethodInfo", "REGISTRY", "estimator_class", "make_method", "method_info",
           "method_names", "method_of", "methods_help"]


@dataclass(frozen=True)
class MethodInfo:
    """One method of the registry.

    Attributes
    ----------
    name : the method's name on the command line and in results.json.
    estimator : ``"module:Class"`` of its estimator.
    summary : one line for help texts.
    role : ``"paper"`` (the paper's method or one of its benchmarks), ``"floor"``,
        ``"variant"`` (ours, labelled as such) or ``"anchor"`` (the field's anchors).
    in_demo : whether `cttm demo` runs it.
    saveable : whether it can be written as a model file (and so trained for deployment
        and run live).
    environment : where it runs when not in cttm's own environment (``"aeon"``:
        `.venv-aeon`, through `cttm.anchors.bridge`).
    """

    name: str
    estimator: str
    summary: str
    role: str
    in_demo: bool = True
    saveable: bool = True
    environment: str | None = None


REGISTRY: tuple[MethodInfo, ...] = (
    MethodInfo("cttm", "cttm.models.cttm:CTTMClassifier",
               "the paper's CTTM: spiking networks, STDP, NHNF, an SVM per τ", "paper"),
    MethodInfo("dtw", "cttm.models.dtw:DTWClassifier",
               "DTW with k nearest neighbours (a paper benchmark)", "paper"),
    MethodInfo("ishii", "cttm.models.ishii:IshiiClassifier",
               "Ishii et al.'s prefix features with an SVM (a paper benchmark)", "paper"),
    MethodInfo("snn-png", "cttm.models.snn_png:SNNPNGClassifier",
               "polychronous-group templates (the paper's SNN-PNG benchmark)", "paper"),
    MethodInfo("prefix-lr", "cttm.models.prefix_lr:PrefixLogisticClassifier",
               "prefix statistics with a logistic regression per τ (the floor)", "floor"),
    MethodInfo("cttm-plus", "cttm.models.cttm_plus:CTTMPlusClassifier",
               "cttm's improved variant (per-τ selection, searched readout)", "variant"),
    MethodInfo("cttm-joint", "cttm.models.cttm_joint:CTTMJointClassifier",
               "spiking responses and prefix statistics in one logistic readout per τ",
               "variant", in_demo=False),
    MethodInfo("snn-strings", "cttm.models.snn_strings:SNNStringsClassifier",
               "spike-string templates (SNN-PNG without group search)", "variant"),
    MethodInfo("minirocket", "cttm.anchors.minirocket:MiniRocketRidgeClassifier",
               "MiniRocket features with a ridge classifier per τ (aeon)", "anchor",
               in_demo=False, saveable=False, environment="aeon"),
    MethodInfo("teaser", "cttm.anchors.teaser:TEASERClassifier",
               "TEASER, an early classifier that decides when to stop (aeon)", "anchor",
               in_demo=False, saveable=False, environment="aeon"),
    MethodInfo("nonmyopic", "cttm.anchors.nonmyopic:NonMyopicClassifier",
               "tslearn's cost-based non-myopic early classifier", "anchor",
               in_demo=False, saveable=False),
)
_BY_NAME = {m.name: m for m in REGISTRY}


def method_names(*, in_demo: bool | None = None, saveable: bool | None = None,
                 role: str | None = None) -> tuple[str, ...]:
    """The names of the methods, in the registry's order, optionally filtered."""
    return tuple(m.name for m in REGISTRY
                 if (in_demo is None or m.in_demo == in_demo)
                 and (saveable is None or m.saveable == saveable)
                 and (role is None or m.role == role))


def method_info(name: str) -> MethodInfo:
    """The registry row of `name` (ConfigError naming the known methods otherwise)."""
    try:
        return _BY_NAME[name]
    except (KeyError, TypeError):
        raise ConfigError(f"Unknown method {name!r}; known methods are "
                          f"{', '.join(method_names())}.") from None


def estimator_class(name: str) -> type:
    """The estimator class of method `name` (imported now)."""
    module, _, cls = method_info(name).estimator.partition(":")
    return getattr(importlib.import_module(module), cls)


def method_of(estimator: Any) -> str:
    """The method name of an estimator (or estimator class) of the registry."""
    cls = estimator if isinstance(estimator, type) else type(estimator)
    path = f"{cls.__module__}:{cls.__name__}"
    for m in REGISTRY:
        if m.estimator == path:
            return m.name
    raise ConfigError(f"{cls.__name__} is not the estimator of any method; known methods are "
                      f"{', '.join(method_names())}.")


def make_method(name: str, *, channel_names: Sequence[str] | None = None,
                sample_rate_hz: float | None = None, seed: int | None = None,
                n_jobs: int | None = None, config: Any = None) -> Any:
    """A new estimator of method `name`, given what every method may take.

    Each argument goes to the estimator only where its constructor has that parameter
    (`seed` as ``random_state``); None leaves the estimator's default.
    """
    cls = estimator_class(name)
    accepted = inspect.signature(cls).parameters
    given = {"channel_names": None if channel_names is None else list(channel_names),
             "sample_rate_hz": sample_rate_hz, "random_state": seed, "n_jobs": n_jobs,
             "config": config}
    return cls(**{k: v for k, v in given.items() if v is not None and k in accepted})


def methods_help(names: Sequence[str] | None = None) -> str:
    """'a, b or c' of the given (default: all) method names, for a help text."""
    names = list(method_names() if names is None else names)
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]
