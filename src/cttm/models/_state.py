"""Helpers the estimators share to turn their fitted state into arrays and back.

Each estimator's `model_state()` returns (meta, arrays): a JSON-serialisable dict of
small fitted values and a dict of named arrays, gathered from its components'
`to_arrays()`; `from_model_state(params, meta, arrays)` rebuilds a fitted estimator from
them with the components' `from_arrays()`, checking that the pieces agree. A failed
check is a DataError; `cttm.models.persist` reports it as a ModelFileError naming the file.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

from cttm._validation import check_taus, stored_array
from cttm.exceptions import CTTMError, DataError

__all__ = ["prefixed", "restore_inputs", "input_meta", "stored_taus", "sub_arrays",
           "meta_value", "pack_ragged", "unpack_ragged"]


def prefixed(prefix: str, arrays: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """`arrays` with every name prefixed (``prefix + name``)."""
    return {f"{prefix}{name}": value for name, value in arrays.items()}


def sub_arrays(arrays: Mapping[str, np.ndarray], prefix: str) -> Mapping[str, np.ndarray]:
    """The arrays whose names start with `prefix`, with the prefix removed.

    A view: an array is looked up in `arrays` only when asked for, so a model file's
    arrays (`cttm.models._modelfile.StoredArrays`) are read only when a component uses
    them, and their declared dtypes and shapes stay visible (`declared`).
    """
    return _Prefixed(arrays, prefix)


class _Prefixed(Mapping[str, np.ndarray]):
    def __init__(self, arrays: Mapping[str, np.ndarray], prefix: str) -> None:
        self._arrays, self._prefix = arrays, prefix
        self._names = [name[len(prefix):] for name in arrays if name.startswith(prefix)]

    def declared(self, name: str) -> tuple[np.dtype, tuple[int, ...]] | None:
        """The dtype and shape `arrays` declares for `name` unread, if it can tell."""
        declared = getattr(self._arrays, "declared", None)
        return None if declared is None else declared(self._prefix + name)

    def __getitem__(self, name: str) -> np.ndarray:
        if not isinstance(name, str) or self._prefix + name not in self._arrays:
            raise KeyError(name)
        return self._arrays[self._prefix + name]

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and self._prefix + name in self._arrays

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


def meta_value(meta: Mapping[str, Any], key: str, kind: type | tuple[type, ...]) -> Any:
    """meta[key], which must be of `kind` (bool is never an int here)."""
    if not isinstance(meta, Mapping) or key not in meta:
        raise DataError(f"The stored fitted state has no {key!r} entry.")
    value = meta[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if (isinstance(value, bool) and bool not in kinds) or not isinstance(value, kinds):
        raise DataError(f"The stored fitted state's {key!r} must be "
                        f"{' or '.join(k.__name__ for k in kinds)}. Got {value!r}.")
    return value


def stored_taus(arrays: Mapping[str, np.ndarray], expected: np.ndarray) -> np.ndarray:
    """The stored τ grid, which must equal the one the estimator's parameters give."""
    taus = stored_array(arrays, "taus", kind="f", shape=(None,), finite=True, owner="model")
    try:
        taus = check_taus(taus)
    except CTTMError as exc:
        raise DataError(f"The stored τ grid is invalid: {exc}") from None
    if taus.shape != expected.shape or not np.allclose(taus, expected, rtol=0, atol=1e-12):
        raise DataError(f"The stored τ grid {taus.tolist()} differs from the one its "
                        f"parameters give, {expected.tolist()}.")
    return taus


def input_meta(model: Any) -> dict[str, Any]:
    """What the model was fitted on: channel count, channel names, sample rate."""
    names = getattr(model, "channel_names_in_", None)
    rate = getattr(model, "sample_rate_hz_", None)
    return {
        "n_channels_in": int(model.n_channels_in_),
        "channel_names_in": None if names is None else [str(n) for n in names],
        "sample_rate_hz": None if rate is None else float(rate),
    }


def restore_inputs(model: Any, meta: Mapping[str, Any], n_channels: int) -> None:
    """Set the model's input record (`EarlyPredictionMixin`) from `input_meta` output.

    The stored channel names and rate must agree with the model's `channel_names` and
    `sample_rate_hz` parameters and with the M channels of its fitted extractor.
    """
    m = meta_value(meta, "n_channels_in", int)
    if m != n_channels:
        raise DataError(f"The stored model expects {m} channels but its feature extractor "
                        f"was fitted on {n_channels}.")
    names = meta.get("channel_names_in")
    given = getattr(model, "channel_names", None)
    expected = None if given is None else [str(c) for c in given]
    if names != expected or (names is not None and len(names) != m):
        raise DataError("The stored channel names disagree with the model's 'channel_names' "
                        "parameter or its channel count.")
    rate = meta.get("sample_rate_hz")
    given_rate = getattr(model, "sample_rate_hz", None)
    if (rate is None) != (given_rate is None) or (rate is not None and (
            isinstance(rate, bool) or not isinstance(rate, int | float)
            or float(rate) != float(given_rate))):
        raise DataError(f"The stored sample rate {rate!r} disagrees with the model's "
                        f"'sample_rate_hz' parameter {given_rate!r}.")
    model.classes_ = np.array([0, 1])
    model.n_channels_in_ = m
    model.channel_names_in_ = None if names is None else np.array(names, dtype=object)
    model.sample_rate_hz_ = None if rate is None else float(rate)


def pack_ragged(series: list[np.ndarray]) -> dict[str, np.ndarray]:
    """Ragged (L_j, M) arrays as one (Σ L_j, M) ``data`` array plus ``offsets``."""
    offsets = np.zeros(len(series) + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([s.shape[0] for s in series])
    return {"data": np.concatenate(series, axis=0).astype(np.float64), "offsets": offsets}


def unpack_ragged(arrays: Mapping[str, np.ndarray], n_columns: int, owner: str
                  ) -> list[np.ndarray]:
    """The arrays packed by `pack_ragged`, checked (non-empty, finite, M columns)."""
    data = stored_array(arrays, "data", kind="f", shape=(None, n_columns), finite=True,
                        owner=owner)
    offsets = stored_array(arrays, "offsets", kind="i", shape=(None,), owner=owner)
    if offsets.size < 2 or offsets[0] != 0 or offsets[-1] != data.shape[0] or \
            np.any(np.diff(offsets) < 1):
        raise DataError(f"The stored {owner}' offsets must rise from 0 to {data.shape[0]} "
                        "in steps >= 1.")
    return [data[offsets[j]:offsets[j + 1]].copy() for j in range(offsets.size - 1)]
