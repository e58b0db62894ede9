"""Safe model files for every estimator: NumPy arrays plus a JSON header, verified on load.

A model file (conventionally ``*.cttm.npz``) holds a fitted estimator of any method
(`METHOD_OF`: CTTMClassifier, DTWClassifier, IshiiClassifier, SNNPNGClassifier,
SNNStringsClassifier, PrefixLogisticClassifier, CTTMPlusClassifier) as named numeric and
string arrays plus a JSON header: the format and cttm versions, the estimator's class and
method name, its parameters (configs as plain values), small fitted values (τ grid, search
records, channel names, sample rate), an optional user section ``extra`` (e.g. a model card
or streaming settings) and a SHA-256 digest over the header and every array
(`cttm.models._modelfile`). Each fitted component turns itself into arrays (`to_arrays`) and
back (`from_arrays`), so loading runs no code from the file, unpickles nothing and sets no
component's attributes from outside. Every value read from the header is checked (types and
bounds) before anything runs, and every failure is a ModelFileError that names the file and
the reason. The digest detects corruption and edits; it is not a signature
(docs/architecture.md, "Model files").
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from cttm._validation import check_taus
from cttm._version import __version__
from cttm.config import (
    CTTMConfig,
    FeatureConfig,
    PolychronyConfig,
    PreprocessConfig,
    config_from_dict,
    config_to_dict,
)
from cttm.exceptions import CTTMError, ModelFileError
from cttm.models._modelfile import (
    MAX_BYTES,
    StoredArrays,
    canonical_json,
    open_container,
    write_container,
)
from cttm.models.cttm import CTTMClassifier
from cttm.models.cttm_plus import DESCRIPTORS, READOUTS, SELECTIONS, CTTMPlusClassifier
from cttm.models.dtw import DTWClassifier
from cttm.models.ishii import IshiiClassifier
from cttm.models.prefix_lr import PrefixLogisticClassifier
from cttm.models.snn_png import SNNPNGClassifier
from cttm.models.snn_strings import SNNStringsClassifier
from cttm.models.svm import NEIGHBOURHOODS, SEARCHES

__all__ = ["FORMAT", "FORMAT_VERSION", "METHOD_OF", "ModelFile", "decode_params",
           "load_model", "load_model_file", "save_model"]

FORMAT = "cttm-model"
FORMAT_VERSION = 2
MAX_EXTRA_BYTES = 4 * 2**20

# Method name (as `cttm evaluate --methods`) of each estimator class.
METHOD_OF: dict[type, str] = {
    CTTMClassifier: "cttm",
    DTWClassifier: "dtw",
    IshiiClassifier: "ishii",
    SNNPNGClassifier: "snn-png",
    SNNStringsClassifier: "snn-strings",
    PrefixLogisticClassifier: "prefix-lr",
    CTTMPlusClassifier: "cttm-plus",
}
_CLASSES = {cls.__name__: cls for cls in METHOD_OF}
_CONFIG_CLASSES = {cls.__name__: cls for cls in (CTTMConfig, PreprocessConfig, FeatureConfig,
                                                  PolychronyConfig)}


class ModelFile(NamedTuple):
    """What `load_model_file` returns: the model and the verified file contents."""

    model: Any
    header: dict[str, Any]
    extra: dict[str, Any] | None
    sha256: str


# -- parameters and configs as JSON ----------------------------------------------------------
def _encode(value: Any, where: str) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        name = type(value).__name__
        if name not in _CONFIG_CLASSES:
            raise ModelFileError(f"Cannot store parameter {where} of type {name}.")
        return {"$config": name, "value": config_to_dict(value)}
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        if not math.isfinite(float(value)):
            raise ModelFileError(f"Cannot store the non-finite parameter {where} = {value!r}.")
        return float(value)
    if isinstance(value, list | tuple | np.ndarray):
        return [_encode(v, f"{where}[{i}]") for i, v in enumerate(value)]
    raise ModelFileError(f"Cannot store parameter {where} of type {type(value).__name__}.")


def decode_params(params: dict[str, Any]) -> dict[str, Any]:
    """Estimator parameters from a header's ``params`` (configs rebuilt, lists as tuples)."""
    try:
        return {name: _decode(value) for name, value in params.items()}
    except (ValueError, TypeError, CTTMError) as exc:
        raise ModelFileError(f"The stored parameters cannot be read ({exc}).") from None


def _decode(value: Any) -> Any:
    if isinstance(value, dict):
        if set(value) != {"$config", "value"} or value["$config"] not in _CONFIG_CLASSES:
            raise ValueError(f"unknown parameter object {sorted(value)[:3]}")
        return config_from_dict(_CONFIG_CLASSES[value["$config"]], value["value"])
    if isinstance(value, list):
        return tuple(_decode(v) for v in value)
    return value


# Bounds on config values read from a file: wide around the paper's values, tight enough
# that no value makes prediction hang or allocate without end (e.g. tail_ms = 1e7).
_CONFIG_BOUNDS: dict[str, tuple[float, float]] = {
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


def _check_config(cfg: Any, where: str, default: Any = None) -> None:
    """Every field of a config (nested) has its default's type and lies in its bounds."""
    default = type(cfg)() if default is None else default
    for f in dataclasses.fields(cfg):
        value, ref = getattr(cfg, f.name), getattr(default, f.name)
        key = f"{where}.{f.name}" if where else f.name
        if dataclasses.is_dataclass(ref):
            if type(value) is not type(ref):
                raise ValueError(f"{key} must be a {type(ref).__name__} table")
            _check_config(value, key, ref)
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
        low, high = _CONFIG_BOUNDS.get(_suffix(key), (-_DEFAULT_BOUND, _DEFAULT_BOUND))
        if not (math.isfinite(value) and low <= value <= high):
            raise ValueError(f"{key} = {value!r} is outside [{low:g}, {high:g}]")


def _suffix(key: str) -> str:
    """'params.config.descriptor.tail_ms' → 'descriptor.tail_ms' (the table's key)."""
    parts = key.split(".")
    return ".".join(parts[-2:])


def _int_in(low: int, high: int, *, none: bool = False, also: tuple = ()) -> Callable:
    def check(v: Any) -> bool:
        if v is None:
            return none
        if v in also and not isinstance(v, bool):
            return True
        return isinstance(v, int) and not isinstance(v, bool) and low <= v <= high
    return check


def _number_in(low: float, high: float, *, none: bool = False, open_low: bool = True
               ) -> Callable:
    def check(v: Any) -> bool:
        if v is None:
            return none
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            return False
        return (low < v if open_low else low <= v) and v <= high
    return check


def _choice(*options: Any) -> Callable:
    return lambda v: any(v is o or (isinstance(v, str) and v == o) for o in options)


def _names(v: Any) -> bool:
    return v is None or (isinstance(v, tuple) and 0 < len(v) <= 100_000 and all(
        isinstance(n, str) for n in v) and len(set(v)) == len(v))


def _grid(v: Any) -> bool:
    if v in ("small", "paper"):
        return True
    return (isinstance(v, tuple) and len(v) == 2 and all(
        isinstance(g, tuple) and 0 < len(g) <= 100 and all(
            isinstance(e, int) and not isinstance(e, bool) and -60 <= e <= 60 for e in g)
        for g in v))


def _window(v: Any) -> bool:
    return v is None or _int_in(0, 1_000_000)(v) or (_number_in(0.0, 1.0)(v) and isinstance(
        v, float))


def _taus(v: Any) -> bool:
    try:
        check_taus(v)
    except (CTTMError, TypeError, ValueError):
        return False
    return isinstance(v, tuple) and len(v) <= 1_000


def _one_or_more(check: Callable[[Any], bool]) -> Callable[[Any], bool]:
    """A value `check` accepts, or a non-empty tuple (at most 100) of such values."""
    def many(v: Any) -> bool:
        if isinstance(v, tuple):
            return 0 < len(v) <= 100 and all(check(x) for x in v)
        return check(v)
    return many


def _is_config(kind: type) -> Callable:
    return lambda v: v is None or type(v) is kind


_PARAM_CHECKS: dict[str, Callable[[Any], bool]] = {
    "config": _is_config(CTTMConfig),
    "preprocess": _is_config(PreprocessConfig),
    "features": _is_config(FeatureConfig),
    "polychrony": _is_config(PolychronyConfig),
    "taus": _taus,
    "grid": _grid,
    "search": _choice(*SEARCHES),
    "neighbourhood": lambda v: type(v) is int and v in NEIGHBOURHOODS,
    "per_tau": _choice(None, True, False),
    "fusion": _choice(None, "concatenate", "average"),
    "channel_names": _names,
    "random_state": _int_in(0, 2**32 - 1, none=True),
    "n_jobs": _int_in(1, 1024, also=(-1,)),
    "n_templates": _int_in(1, 100_000),
    "n_neighbors": _int_in(1, 100_000),
    "window": _window,
    "normalize": _choice(None, "path", "n+m"),
    "n_features": _int_in(1, 10_000, none=True),
    "sample_rate_hz": _number_in(0.0, 1e6, none=True),
    "inner_folds": _int_in(2, 1_000, none=True),
    "jaccard_threshold": _number_in(0.0, 1.0),
    "channels": _choice("all", "selected"),
    "C": _number_in(0.0, 1e12),
    "max_iter": _int_in(1, 10_000_000),
    "selection": _choice(*SELECTIONS),
    "descriptor": _one_or_more(_choice(*DESCRIPTORS)),
    "readout": _one_or_more(_choice(*READOUTS)),
    "n_windows": _int_in(1, 1_000),
    "sample_period_ms": _int_in(1, 1_000, none=True),
}
# Where a parameter name means something else in one estimator (CTTM+'s n_features holds
# candidates for m).
_CLASS_PARAM_CHECKS: dict[type, dict[str, Callable[[Any], bool]]] = {
    CTTMPlusClassifier: {"n_features": _one_or_more(_int_in(1, 10_000))},
}


def _check_params(cls: type, params: dict[str, Any]) -> None:
    expected = set(cls().get_params(deep=False))
    if set(params) != expected:
        raise ValueError(f"the parameters {sorted(params)} are not those of {cls.__name__} "
                         f"({sorted(expected)})")
    checks = {**_PARAM_CHECKS, **_CLASS_PARAM_CHECKS.get(cls, {})}
    for name, value in params.items():
        check = checks.get(name)
        if check is None or not check(value):
            raise ValueError(f"parameter {name} = {_short(value)} is out of bounds or of the "
                             "wrong type")
        if dataclasses.is_dataclass(value):
            _check_config(value, name)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


# -- save --------------------------------------------------------------------------------------
def save_model(model: Any, path: str | Path, *, extra: dict[str, Any] | None = None) -> Path:
    """Write a fitted estimator to `path` (conventionally ``*.cttm.npz``).

    Parameters
    ----------
    model : a fitted estimator of one of the methods (`METHOD_OF`)
    path : str or Path
    extra : dict, optional
        A JSON-serialisable section stored in the header and covered by the digest (e.g.
        the model card of `cttm train`, or streaming settings); `load_model_file` returns it.

    Returns
    -------
    Path
    """
    cls = type(model)
    if cls not in METHOD_OF:
        raise ModelFileError(
            f"Cannot save a {cls.__name__}; model files hold "
            f"{', '.join(c.__name__ for c in METHOD_OF)}.")
    if extra is not None:
        if not isinstance(extra, dict):
            raise ModelFileError(f"extra must be a dict of JSON values. Got "
                                 f"{type(extra).__name__}.")
        try:
            size = len(canonical_json(extra))
        except (TypeError, ValueError) as exc:
            raise ModelFileError(f"extra is not JSON-serialisable: {exc}.") from None
        if size > MAX_EXTRA_BYTES:
            raise ModelFileError(f"extra is {size} bytes of JSON, more than {MAX_EXTRA_BYTES}.")
    meta, arrays = model.model_state()
    params = {name: _encode(value, name)
              for name, value in model.get_params(deep=False).items()}
    try:  # refuse to write what the loader would refuse
        _check_params(cls, {k: _decode(v) for k, v in params.items()})
    except (ValueError, CTTMError) as exc:
        raise ModelFileError(f"Cannot save this {cls.__name__}: {exc}.") from None
    header = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "cttm_version": __version__,
        "estimator": cls.__name__,
        "method": METHOD_OF[cls],
        "params": params,
        "fitted": meta,
        "extra": extra,
    }
    written, _, _ = write_container(path, header, arrays)
    return written


# -- load --------------------------------------------------------------------------------------
def _check_version(path: Path) -> Callable[[dict[str, Any]], None]:
    def check(header: dict[str, Any]) -> None:
        if header.get("format") != FORMAT:
            raise ModelFileError(f"{path}: not a cttm model file (format "
                                 f"{_short(header.get('format'))}).")
        version = header.get("format_version")
        if version != FORMAT_VERSION:
            hint = (" Version 1 files did not protect their header with the digest; "
                    "retrain and save the model with this cttm.") if version == 1 else \
                " Retrain the model or use the matching cttm version."
            raise ModelFileError(
                f"{path}: model format version {_short(version)} (written by cttm "
                f"{_short(header.get('cttm_version'))}); this cttm {__version__} reads "
                f"version {FORMAT_VERSION}.{hint}")
    return check


def load_model_file(path: str | Path, *, max_bytes: int = MAX_BYTES) -> ModelFile:
    """Read, verify and rebuild a model file: (model, header, extra, sha256).

    Predictions of the model equal the saved model's exactly. `max_bytes` bounds the
    bytes read and decompressed before the digest is verified.
    """
    path = Path(path)
    with open_container(path, max_bytes=max_bytes, check_header=_check_version(path)) as (
            header, arrays):
        return _rebuild(path, header, arrays)


def _rebuild(path: Path, header: dict[str, Any], arrays: StoredArrays) -> ModelFile:
    """The estimator of an open model file; its arrays are read as its components ask."""
    try:
        name = header.get("estimator")
        if name not in _CLASSES:
            raise ValueError(f"unknown estimator {_short(name)}")
        cls = _CLASSES[name]
        if header.get("method") != METHOD_OF[cls]:
            raise ValueError(f"method {_short(header.get('method'))} does not match {name}")
        raw = header.get("params")
        meta = header.get("fitted")
        extra = header.get("extra")
        if not isinstance(raw, dict) or not isinstance(meta, dict) or not (
                extra is None or isinstance(extra, dict)):
            raise ValueError("the header's params, fitted or extra entry is not an object")
        params = {k: _decode(v) for k, v in raw.items()}
        if "grid" in params and "search" not in params and "search" in cls().get_params():
            params["search"] = "exhaustive"  # files from before the search option
        if "search" in params and "neighbourhood" not in params and \
                "neighbourhood" in cls().get_params():
            params["neighbourhood"] = 8  # files from before the option: the 8-neighbour climb
        _check_params(cls, params)
        model = cls.from_model_state(params, meta, arrays)
    except ModelFileError:
        raise
    except (ValueError, TypeError, KeyError, IndexError, CTTMError) as exc:
        raise ModelFileError(f"{path}: the model cannot be rebuilt ({exc}); the file is "
                             "corrupt, was edited, or was not written by cttm.") from None
    # What the rebuilt estimator would save is what the file may hold: an array no
    # component read is refused, never decompressed.
    unknown = sorted(set(arrays) - set(model.model_state()[1]))
    if unknown:
        more = f" and {len(unknown) - 5} more" if len(unknown) > 5 else ""
        raise ModelFileError(f"{path}: the file holds array(s) {unknown[:5]}{more} that are "
                             f"not part of a {name}'s state; the file was edited or was not "
                             "written by cttm.")
    return ModelFile(model=model, header=header, extra=extra, sha256=arrays.verify())


def load_model(path: str | Path) -> Any:
    """Read a model written by `save_model`; predictions equal the saved model's exactly."""
    return load_model_file(path).model
