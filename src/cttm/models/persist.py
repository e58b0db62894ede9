"""Safe model files: a fitted CTTMClassifier as NumPy arrays plus a JSON header.

A model file is one `.npz` archive (written with `numpy.savez_compressed`, read with
`allow_pickle=False`): every fitted quantity is a numeric or string array, and a
`__header__` entry holds JSON with the format version, the cttm version, the estimator's
parameters, the config as TOML and a SHA-256 digest of every array. Loading rebuilds the
estimator from those values only — nothing in the file is ever executed or unpickled — and
refuses a file whose digest, format version or structure does not match, naming why.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from cttm._validation import check_fitted
from cttm._version import __version__
from cttm.config import CTTMConfig, from_toml, to_toml
from cttm.encoding.quantize import PercentileQuantizer
from cttm.exceptions import ModelFileError
from cttm.features.extractor import FeatureExtractor
from cttm.models.cttm import CTTMClassifier
from cttm.models.snn_bank import SNNBank
from cttm.models.svm import RBFSVMState
from cttm.snn.topology import Network

__all__ = ["FORMAT", "FORMAT_VERSION", "load_model", "save_model"]

FORMAT = "cttm-model"
FORMAT_VERSION = 1
_NETWORK_ARRAYS = ("post", "delay_ms", "weights", "a", "b", "c", "d")


def _digest(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        arr = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(arr.dtype).encode())
        h.update(str(arr.shape).encode())
        h.update(arr.tobytes())
    return h.hexdigest()


def _strings(values: Any) -> np.ndarray:
    return np.array([str(v) for v in values], dtype=np.str_)


def save_model(model: CTTMClassifier, path: str | Path) -> Path:
    """Write a fitted CTTMClassifier to `path` (conventionally `*.cttm.npz`)."""
    check_fitted(model, ("extractor_", "quantizer_", "bank_", "svms_", "taus_"))
    arrays: dict[str, np.ndarray] = {}
    ex, qu, bank = model.extractor_, model.quantizer_, model.bank_
    arrays["extractor/mean"] = np.asarray(ex.mean_)
    arrays["extractor/scale"] = np.asarray(ex.scale_)
    arrays["extractor/channels"] = _strings(ex.feature_names_in_)
    arrays["extractor/encodings"] = _strings(ex.encoding_names_)
    arrays["extractor/selected_names"] = _strings(ex.selected_names_)
    arrays["extractor/selected_indices"] = np.asarray(ex.selected_indices_, dtype=np.int64)
    if ex.ranking_ is not None:
        for col in ex.ranking_.columns:
            values = ex.ranking_[col].to_numpy()
            arrays[f"ranking/{col}"] = values.astype(np.float64) if col == "chi2" else (
                values.astype(np.int64) if col == "rank" else _strings(values))
    arrays["quantizer/low"] = np.asarray(qu.low_)
    arrays["quantizer/high"] = np.asarray(qu.high_)
    arrays["quantizer/constant"] = np.asarray(qu.constant_, dtype=bool)
    arrays["quantizer/features"] = _strings(qu.feature_names_in_)
    for i, (net, lv) in enumerate(zip(bank.networks, bank.level_neurons, strict=True)):
        for name in _NETWORK_ARRAYS:
            arrays[f"network{i}/{name}"] = np.asarray(getattr(net, name))
        arrays[f"network{i}/scalars"] = np.array([net.n_excitatory, net.w_max, net.v_init_mv],
                                                 dtype=np.float64)
        arrays[f"network{i}/level_neurons"] = np.asarray(lv, dtype=np.int64)
    for t, states in enumerate(model.svms_):
        for j, state in enumerate(states):
            for name, value in state.to_arrays().items():
                arrays[f"svm{t}_{j}/{name}"] = np.asarray(value)
    arrays["taus"] = np.asarray(model.taus_, dtype=np.float64)
    params = model.get_params(deep=False)
    header = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "cttm_version": __version__,
        "config_toml": to_toml(model._config()),
        "params": {
            "taus": [float(t) for t in params["taus"]],
            "grid": params["grid"] if isinstance(params["grid"], str)
            else [list(map(int, g)) for g in params["grid"]],
            "per_tau": params["per_tau"], "fusion": params["fusion"],
            "channel_names": None if params["channel_names"] is None
            else [str(c) for c in params["channel_names"]],
            "random_state": int(params["random_state"]), "n_jobs": int(params["n_jobs"]),
        },
        "n_networks": bank.n_features,
        "svm_shape": [len(model.svms_), len(model.svms_[0])],
        "n_channels_in": int(model.n_channels_in_),
        "search": model.search_,
        "sample_period_ms": bank.sample_period_ms,
        "stimulus_current": bank.stimulus_current,
        "sha256": _digest(arrays),
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as fh:
        np.savez_compressed(fh, __header__=np.array(json.dumps(header)), **arrays)
    return path


def _read(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except FileNotFoundError:
        raise ModelFileError(f"{path}: no such model file.") from None
    except (ValueError, OSError, zipfile.BadZipFile, EOFError, KeyError) as exc:
        raise ModelFileError(f"{path}: not a readable cttm model file ({exc}).") from None
    if "__header__" not in arrays:
        raise ModelFileError(f"{path}: no header; not a cttm model file.")
    try:
        header = json.loads(str(arrays.pop("__header__")))
    except json.JSONDecodeError:
        raise ModelFileError(
            f"{path}: the header is not valid JSON; the file is corrupt.") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise ModelFileError(f"{path}: not a cttm model file (format {header.get('format')!r}).")
    version = header.get("format_version")
    if version != FORMAT_VERSION:
        raise ModelFileError(
            f"{path}: model format version {version} (written by cttm "
            f"{header.get('cttm_version')}); this cttm {__version__} reads version "
            f"{FORMAT_VERSION}. Retrain the model or use the matching cttm version."
        )
    if header.get("sha256") != _digest(arrays):
        raise ModelFileError(
            f"{path}: the arrays do not match the file's checksum; the file was altered or "
            "corrupted, so it is refused."
        )
    return header, arrays


def load_model(path: str | Path) -> CTTMClassifier:
    """Read a model written by `save_model`; predictions equal the saved model's exactly."""
    path = Path(path)
    header, a = _read(path)
    try:
        cfg = from_toml(CTTMConfig, header["config_toml"])
        p = header["params"]
        grid = p["grid"] if isinstance(p["grid"], str) else tuple(tuple(g) for g in p["grid"])
        model = CTTMClassifier(
            cfg, taus=tuple(p["taus"]), grid=grid, per_tau=p["per_tau"], fusion=p["fusion"],
            channel_names=p["channel_names"], random_state=p["random_state"],
            n_jobs=p["n_jobs"],
        )
        ex = FeatureExtractor(cfg.preprocess, cfg.features, p["channel_names"])
        ex.mean_ = a["extractor/mean"]
        ex.scale_ = a["extractor/scale"]
        ex.feature_names_in_ = a["extractor/channels"].astype(object)
        ex.n_channels_in_ = ex.n_features_in_ = int(ex.feature_names_in_.shape[0])
        ex.encoding_names_ = a["extractor/encodings"].tolist()
        ex.selected_names_ = a["extractor/selected_names"].tolist()
        ex.selected_indices_ = a["extractor/selected_indices"]
        ranking_cols = [k.split("/", 1)[1] for k in a if k.startswith("ranking/")]
        ex.ranking_ = pd.DataFrame({c: a[f"ranking/{c}"] for c in ranking_cols}) \
            if ranking_cols else None
        qu = PercentileQuantizer.from_config(cfg.quantize, feature_names=ex.selected_names_)
        qu.low_, qu.high_ = a["quantizer/low"], a["quantizer/high"]
        qu.constant_ = a["quantizer/constant"]
        qu.feature_names_in_ = a["quantizer/features"].astype(object)
        qu.n_features_in_ = int(qu.low_.shape[0])
        networks, maps = [], []
        for i in range(int(header["n_networks"])):
            scalars = a[f"network{i}/scalars"]
            networks.append(Network(
                **{name: a[f"network{i}/{name}"] for name in _NETWORK_ARRAYS},
                n_excitatory=int(scalars[0]), w_max=float(scalars[1]),
                v_init_mv=float(scalars[2]),
            ))
            maps.append(a[f"network{i}/level_neurons"])
        bank = SNNBank(networks=tuple(networks), level_neurons=tuple(maps),
                       descriptor=cfg.descriptor,
                       sample_period_ms=int(header["sample_period_ms"]),
                       stimulus_current=float(header["stimulus_current"]))
        n_tau, n_svm = header["svm_shape"]
        svms = []
        for t in range(n_tau):
            svms.append([RBFSVMState.from_arrays({
                k.split("/", 1)[1]: v for k, v in a.items() if k.startswith(f"svm{t}_{j}/")})
                for j in range(n_svm)])
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise ModelFileError(f"{path}: the model file is incomplete or malformed ({exc}).") \
            from None
    model.extractor_, model.quantizer_, model.bank_ = ex, qu, bank
    model.svms_ = svms
    model.search_ = header.get("search", [])
    model.taus_ = a["taus"]
    model.classes_ = np.array([0, 1])
    model.n_channels_in_ = int(header["n_channels_in"])
    return model
