"""Safe model files for every estimator: NumPy arrays plus a JSON header, verified on load.

A model file (conventionally ``*.cttm.npz``) holds a fitted estimator of any method
(`METHOD_OF`: CTTMClassifier, DTWClassifier, IshiiClassifier, SNNPNGClassifier,
SNNStringsClassifier, PrefixLogisticClassifier, CTTMPlusClassifier, CTTMJointClassifier) as
named numeric and string arrays plus a JSON header: the format and cttm versions, the
estimator's class and method name, its parameters (configs as plain values), small fitted
values (τ grid, search records, channel names, sample rate), an optional user section
``extra`` (e.g. a model card or streaming settings) and a SHA-256 digest over the header and
every array (`cttm.models._modelfile`). Each fitted component turns itself into arrays
(`to_arrays`) and back (`from_arrays`), so loading runs no code from the file, unpickles
nothing and sets no component's attributes from outside. Every value read from the header is
checked (types and bounds) before anything runs, and every failure is a ModelFileError that
names the file and the reason. The digest detects corruption and edits; it is not a
signature (docs/architecture.md, "Model files").
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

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
from cttm.models._constraints import check_parameters
from cttm.models._modelfile import (
    MAX_BYTES,
    StoredArrays,
    canonical_json,
    open_container,
    write_container,
)
from cttm.models.registry import estimator_class, method_names

__all__ = ["FORMAT", "FORMAT_VERSION", "METHOD_OF", "ModelFile", "decode_params",
           "load_model", "load_model_file", "save_model"]

FORMAT = "cttm-model"
FORMAT_VERSION = 2
MAX_EXTRA_BYTES = 4 * 2**20

# Method name (as `cttm evaluate --methods`) of each estimator class that can be saved: the
# registry's saveable rows.
METHOD_OF: dict[type, str] = {estimator_class(name): name
                              for name in method_names(saveable=True)}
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


def _check_params(cls: type, params: dict[str, Any]) -> None:
    """The parameters read from a file are exactly the class's, each within its declared
    constraints (`cttm.models._constraints`)."""
    check_parameters(cls, params, exact=True)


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
