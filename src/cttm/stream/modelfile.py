"""Streaming model files: a safe model file plus its streaming settings.

The model is written by `cttm.models.persist.save_model` (NumPy arrays + JSON, never
pickle). The streaming settings (`StreamingSpec`: mode, τ(n) schedule, window, trigger
policy, channels, rate) go into the model file's ``extra`` section, covered by the file's
digest, when the model file format has one; otherwise into a companion
``<model file>.stream.json`` that records the SHA-256 of the model file's bytes, so that a
settings file never travels with another model. Either way `load_streaming_model` refuses
a mismatch with a ModelFileError naming the file.
"""

from __future__ import annotations

import hashlib
import inspect
import json
from pathlib import Path
from typing import Any

from cttm._version import __version__
from cttm.exceptions import ConfigError, ModelFileError
from cttm.stream.predictor import StreamingSpec

__all__ = ["load_streaming_model", "model_description", "save_streaming_model"]

FORMAT = "cttm-streaming"
FORMAT_VERSION = 1
_KEY = "streaming"


def _companion(path: Path) -> Path:
    return path.with_name(path.name + ".stream.json")


def _file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _save_accepts_extra() -> bool:
    from cttm.models import persist

    return "extra" in inspect.signature(persist.save_model).parameters


def save_streaming_model(model: Any, spec: StreamingSpec, path: str | Path) -> Path:
    """Write `model` and its streaming settings; returns the model file's path."""
    from cttm.models import persist

    path = Path(path)
    settings = {"format": FORMAT, "format_version": FORMAT_VERSION, "spec": spec.to_dict()}
    if _save_accepts_extra():
        persist.save_model(model, path, extra={_KEY: settings})
        _companion(path).unlink(missing_ok=True)
        return path
    persist.save_model(model, path)
    settings["model_sha256"] = _file_sha256(path)
    _companion(path).write_text(json.dumps(settings, indent=2), encoding="utf-8")
    return path


def _read_settings(settings: Any, where: Path) -> StreamingSpec:
    if not isinstance(settings, dict) or settings.get("format") != FORMAT:
        raise ModelFileError(f"{where}: no cttm streaming settings.")
    if settings.get("format_version") != FORMAT_VERSION:
        raise ModelFileError(f"{where}: streaming settings version "
                             f"{settings.get('format_version')!r}; this cttm {__version__} "
                             f"reads version {FORMAT_VERSION}.")
    try:
        return StreamingSpec.from_dict(settings["spec"])
    except (KeyError, ConfigError) as exc:
        raise ModelFileError(f"{where}: the streaming settings are malformed ({exc}).") \
            from None


def load_streaming_model(path: str | Path) -> tuple[Any, StreamingSpec, str]:
    """(model, spec, model file SHA-256) of a file written by `save_streaming_model`."""
    from cttm.models import persist

    path = Path(path)
    load_file = getattr(persist, "load_model_file", None)
    if load_file is not None:
        loaded = load_file(path)
        extra = loaded.extra or {}
        if _KEY in extra:
            return loaded.model, _read_settings(extra[_KEY], path), str(loaded.sha256)
        model = loaded.model
    else:
        model = persist.load_model(path)
    companion = _companion(path)
    if not companion.is_file():
        raise ModelFileError(
            f"{path}: the model file holds no streaming settings and {companion.name} is "
            "missing. Build streaming models with 'cttm train-live'.")
    try:
        settings = json.loads(companion.read_text(encoding="utf-8"))
    except json.JSONDecodeError:
        raise ModelFileError(f"{companion}: not valid JSON.") from None
    sha = _file_sha256(path)
    if not isinstance(settings, dict) or settings.get("model_sha256") != sha:
        raise ModelFileError(
            f"{companion}: these streaming settings belong to another model file (its "
            f"SHA-256 does not match {path.name}); rebuild them with 'cttm train-live'.")
    return model, _read_settings(settings, companion), sha


def model_description(spec: StreamingSpec, sha256: str) -> dict[str, str]:
    """What the outlets announce about the model (LSL stream description fields)."""
    return {
        "model_sha256": sha256, "cttm_version": __version__, "mode": spec.mode,
        "method": spec.method, "policy": json.dumps(spec.policy.to_dict(), sort_keys=True),
        "sample_rate_hz": f"{spec.sample_rate_hz:g}",
    }
