"""One validation path with one message shape for everything users pass to cttm.

Messages follow the pattern "<what> <is wrong>. Got <value>[. <hint>]" so that a user
reading one error knows where to look (docs/architecture.md). Callers pass a `describe`
function when they can name an event better than by its index (subject, trial).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from cttm.exceptions import ConfigError, DataError, NotFittedError

__all__ = [
    "check_events",
    "check_labels",
    "check_groups",
    "check_taus",
    "check_fitted",
    "check_positive_int",
    "check_n_jobs",
    "check_fraction",
    "check_choice",
    "describe_event_default",
    "stored_array",
]


def describe_event_default(k: int) -> str:
    return f"Event {k}"


def check_positive_int(value: Any, name: str, *, minimum: int = 1) -> int:
    """Return `value` as int when it is an integer ≥ minimum, else raise ConfigError."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ConfigError(f"The '{name}' parameter must be an int >= {minimum}. Got {value!r}.")
    if value < minimum:
        raise ConfigError(f"The '{name}' parameter must be an int >= {minimum}. Got {value!r}.")
    return int(value)


def check_n_jobs(value: Any, name: str = "n_jobs") -> int:
    """joblib's n_jobs: a non-zero int; -1 means every core, -2 all but one, ..."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value == 0:
        raise ConfigError(f"The '{name}' parameter must be a non-zero int (1: one job, -1: "
                          f"every core). Got {value!r}.")
    return int(value)


def check_fraction(value: Any, name: str, *, low: float = 0.0, high: float = 1.0,
                   low_inclusive: bool = False) -> float:
    """Return `value` as float when it lies in (low, high] (or [low, high])."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"The '{name}' parameter must be a number. Got {value!r}.") from None
    ok_low = v >= low if low_inclusive else v > low
    if not (ok_low and v <= high and np.isfinite(v)):
        bracket = "[" if low_inclusive else "("
        raise ConfigError(
            f"The '{name}' parameter must be in the range {bracket}{low}, {high}]. Got {value!r}."
        )
    return v


def check_choice(value: Any, name: str, choices: Sequence[str]) -> str:
    if value not in choices:
        options = ", ".join(repr(c) for c in choices)
        raise ConfigError(f"The '{name}' parameter must be one of {options}. Got {value!r}.")
    return str(value)


def check_taus(taus: Any) -> np.ndarray:
    """Observation fractions τ: a non-empty, strictly increasing sequence in (0, 1]."""
    try:
        arr = np.asarray(taus, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise ConfigError(f"taus must be numbers in (0, 1]. Got {taus!r}.") from None
    if arr.size == 0:
        raise ConfigError("taus must hold at least one observation fraction. Got none.")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0) or np.any(arr > 1):
        raise ConfigError(f"taus must be numbers in (0, 1]. Got {arr.tolist()}.")
    if np.any(np.diff(arr) <= 0):
        raise ConfigError(f"taus must be strictly increasing. Got {arr.tolist()}.")
    return arr


def check_events(
    X: Any,
    *,
    n_channels: int | None = None,
    name: str = "X",
    describe: Callable[[int], str] = describe_event_default,
    allow_nan: bool = False,
    fitted_hint: str = "Did you apply the same FeatureExtractor?",
    estimator_name: str = "the model",
) -> list[np.ndarray]:
    """Validate a ragged batch of event matrices and return them as float64 arrays.

    Parameters
    ----------
    X : sequence of array-like of shape (L_k, M)
        Event matrices X_k (§III), time-major.
    n_channels : int, optional
        The number of channels the caller expects (e.g. what a model was fitted on).
    describe : callable
        Maps an event index to its name in messages ("Event 17 (subject 'P03', trial 2)").
    estimator_name : str
        Who expects `n_channels` (a class name), for scikit-learn's wording of that error.

    Messages carry scikit-learn's key phrases ("Complex data not supported", "0
    feature(s)", "X has m features, but … is expecting M features as input", "NaN",
    "inf") besides naming the event, so code and checks written for scikit-learn
    recognise them.

    Returns
    -------
    list of ndarray of shape (L_k, M), dtype float64

    Examples
    --------
    >>> check_events([[[1.0, 2.0]], [[3.0, 4.0], [5.0, 6.0]]])[1].shape
    (2, 2)
    """
    if isinstance(X, np.ndarray) and X.ndim == 3:
        X = list(X)
    if isinstance(X, np.ndarray | str | bytes) or not isinstance(X, Sequence):
        raise DataError(
            f"{name} must be a sequence of event matrices of shape (L_k, M). "
            f"Got {type(X).__name__}."
        )
    if len(X) == 0:
        raise DataError(f"{name} holds no events. At least one event is needed.")
    out: list[np.ndarray] = []
    expected = n_channels
    for k, xk in enumerate(X):
        if np.iscomplexobj(xk):
            raise DataError(f"{describe(k)} holds complex values. Complex data not supported: "
                            "event matrices must be real.")
        try:
            arr = np.asarray(xk, dtype=np.float64)
        except (TypeError, ValueError):
            raise DataError(
                f"{describe(k)} holds non-numeric values; event matrices must be numbers."
            ) from None
        if arr.ndim != 2:
            raise DataError(
                f"{describe(k)} must be a 2-D array of shape (L_k, M). Got shape {arr.shape}."
            )
        if arr.shape[0] == 0:
            raise DataError(f"{describe(k)} is empty (0 samples); every event needs a sample.")
        if arr.shape[1] == 0:
            raise DataError(f"{describe(k)} has 0 feature(s) (shape={arr.shape}) while a "
                            "minimum of 1 is required: every event needs a channel.")
        if expected is None:
            expected = arr.shape[1]
        elif arr.shape[1] != expected:
            if n_channels is None:
                raise DataError(f"{describe(k)} has {arr.shape[1]} channels but event 0 has "
                                f"{expected}.")
            raise DataError(
                f"{describe(k)} has {arr.shape[1]} channels but the model was fitted on "
                f"{expected} (X has {arr.shape[1]} features, but {estimator_name} is "
                f"expecting {expected} features as input). {fitted_hint}"
            )
        if not allow_nan and not np.all(np.isfinite(arr)):
            bad = np.argwhere(~np.isfinite(arr))[0]
            value = arr[bad[0], bad[1]]
            word = "NaN" if np.isnan(value) else ("inf" if value > 0 else "-inf")
            raise DataError(
                f"{describe(k)} contains {word} at sample {bad[0]}, channel {bad[1]}; event "
                "matrices must be finite."
            )
        out.append(arr)
    return out


def check_labels(y: Any, n_events: int | None = None, *, name: str = "y") -> np.ndarray:
    """Labels as an int64 array of 0 (keep) and 1 (give)."""
    arr = np.asarray(y)
    if arr.ndim != 1:
        raise DataError(f"{name} must be a 1-D array of labels. Got shape {arr.shape}.")
    if n_events is not None and arr.shape[0] != n_events:
        raise DataError(f"{name} has {arr.shape[0]} labels but there are {n_events} events.")
    if arr.dtype.kind not in "iub":
        if arr.dtype.kind == "f" and np.all(np.isin(arr, [0.0, 1.0])):
            arr = arr.astype(np.int64)
        else:
            raise DataError(
                f"{name} must hold 0 (keep) and 1 (give). Got values of type {arr.dtype}."
            )
    unknown = np.setdiff1d(np.unique(arr), [0, 1])
    if unknown.size:
        raise DataError(
            f"{name} must hold 0 (keep) and 1 (give). Got unknown label(s) {unknown.tolist()}."
        )
    return arr.astype(np.int64)


def check_groups(groups: Any, n_events: int, *, name: str = "groups") -> np.ndarray:
    if groups is None:
        raise DataError(
            f"{name} is required: pass the subject id of every event "
            "(leave-one-subject-out needs it)."
        )
    arr = np.asarray(groups)
    if arr.ndim != 1 or arr.shape[0] != n_events:
        raise DataError(f"{name} must have one entry per event ({n_events}). Got {arr.shape}.")
    return arr


def check_fitted(estimator: Any, attributes: Sequence[str]) -> None:
    """Raise NotFittedError naming the estimator when any fitted attribute is missing."""
    if not all(hasattr(estimator, a) for a in attributes):
        raise NotFittedError(
            f"This {type(estimator).__name__} instance is not fitted yet. Call 'fit' with "
            "appropriate arguments before using this estimator."
        )


_STORED_KINDS = {"f": ("f", np.float64), "i": ("iu", np.int64), "b": ("b", np.bool_),
                 "U": ("U", np.str_)}


def _check_stored(name: str, dtype: np.dtype, got: tuple[int, ...], *, kind: str,
                  shape: Sequence[int | None] | None, owner: str) -> None:
    if dtype.kind not in _STORED_KINDS[kind][0]:
        raise DataError(f"The stored {owner} array {name!r} must have dtype kind "
                        f"{kind!r}. Got {dtype}.")
    if shape is not None and (len(got) != len(shape) or any(
            want is not None and g != want for g, want in zip(got, shape, strict=True))):
        want_text = "(" + ", ".join("n" if s is None else str(s) for s in shape) + \
            ("," if len(shape) == 1 else "") + ")"
        raise DataError(f"The stored {owner} array {name!r} must have shape {want_text}. "
                        f"Got {tuple(got)}.")


def stored_array(arrays: Any, name: str, *, kind: str, shape: Sequence[int | None] | None = None,
                 finite: bool = False, owner: str = "state") -> np.ndarray:
    """Array `name` of a fitted component's stored state (`from_arrays`), checked.

    `kind` is "f" (float64), "i" (int64), "b" (bool) or "U" (str); `shape` gives each
    dimension (None: any length). A missing entry, another dtype, another shape or a
    non-finite float (with `finite`) is a DataError naming `owner` and `name`. Where
    `arrays` can tell an array's dtype and shape before reading it (a model file's
    `declared`), they are checked first, so a wrong one is refused unread.
    """
    if not hasattr(arrays, "get") or name not in arrays:
        raise DataError(f"The stored {owner} has no array {name!r}.")
    declared = getattr(arrays, "declared", None)
    known = None if declared is None else declared(name)
    if known is not None:  # a model file's arrays: refuse from the declaration, unread
        _check_stored(name, *known, kind=kind, shape=shape, owner=owner)
    arr = np.asarray(arrays[name])
    _check_stored(name, arr.dtype, arr.shape, kind=kind, shape=shape, owner=owner)
    out = arr.astype(_STORED_KINDS[kind][1])
    if finite and not np.all(np.isfinite(out)):
        raise DataError(f"The stored {owner} array {name!r} holds non-finite values.")
    return out
