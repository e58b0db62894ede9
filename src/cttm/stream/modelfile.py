"""Streaming model files: a safe model file whose ``extra`` section holds the streaming
settings (docs/architecture.md, "Streaming").

The model is written by `cttm.models.persist.save_model` (NumPy arrays + JSON, never
pickle); the `StreamingSpec` — mode, τ(n) schedule, window, trigger policy, channels,
rate — goes into the file's ``extra`` section under ``streaming``, covered by the file's
digest, so settings and model cannot be separated or edited apart. `load_streaming_model`
refuses a file without them with a ModelFileError naming the file.
"""

from __future__ import annotations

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


def save_streaming_model(model: Any, spec: StreamingSpec, path: str | Path, *,
                         card: dict[str, Any] | None = None) -> Path:
    """Write `model` with its streaming settings (and a model card, as `cttm.deploy`
    builds it, under ``card``); returns the model file's path."""
    from cttm.models.persist import save_model

    settings = {"format": FORMAT, "format_version": FORMAT_VERSION, "spec": spec.to_dict()}
    extra: dict[str, Any] = {_KEY: settings}
    if card is not None:
        extra["card"] = card
    return save_model(model, path, extra=extra)


def load_streaming_model(path: str | Path) -> tuple[Any, StreamingSpec, str]:
    """(model, spec, the file's SHA-256 digest) of a file from `save_streaming_model`."""
    from cttm.models.persist import load_model_file

    path = Path(path)
    loaded = load_model_file(path)
    settings = (loaded.extra or {}).get(_KEY)
    if not isinstance(settings, dict) or settings.get("format") != FORMAT:
        raise ModelFileError(
            f"{path}: the model file holds no streaming settings; build streaming models "
            "with 'cttm train-live'.")
    if settings.get("format_version") != FORMAT_VERSION:
        raise ModelFileError(
            f"{path}: streaming settings version {settings.get('format_version')!r}; this "
            f"cttm {__version__} reads version {FORMAT_VERSION}.")
    try:
        spec = StreamingSpec.from_dict(settings["spec"])
    except (KeyError, ConfigError) as exc:
        raise ModelFileError(f"{path}: the streaming settings are malformed ({exc}).") \
            from None
    return loaded.model, spec, str(loaded.sha256)


def model_description(spec: StreamingSpec, sha256: str) -> dict[str, str]:
    """What the outlets announce about the model (LSL stream description fields)."""
    return {
        "model_sha256": sha256, "cttm_version": __version__, "mode": spec.mode,
        "method": spec.method, "policy": json.dumps(spec.policy.to_dict(), sort_keys=True),
        "sample_rate_hz": f"{spec.sample_rate_hz:g}",
    }
