"""EWMA smoothing and per-channel z-scoring of raw channels (§V-B, docs/methods.md §2).

Both steps are causal or stateless per sample, so a partial observation X_k^τ is smoothed
exactly as the first n_τ samples of the full event: nothing here looks ahead.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from cttm._types import FloatArray
from cttm._validation import check_fraction
from cttm.exceptions import DataError

__all__ = ["ewma", "fit_standardizer", "standardize"]


def ewma(x: FloatArray, weight: float = 0.2) -> FloatArray:
    """Exponentially weighted moving average along time, per channel (§V-B).

    z_0 = x_0 and z_t = w·x_t + (1 − w)·z_{t−1}, with w = `weight` (the paper's empirical
    0.2). It is causal: z_t depends on x_0..x_t only. ``weight=1`` returns `x` unchanged,
    which is how to skip smoothing when recordings were smoothed upstream.

    Parameters
    ----------
    x : ndarray of shape (L, M) or (L,)
        A recording or an event matrix X_k, time-major.
    weight : float in (0, 1]
        The EWMA weight w.

    Returns
    -------
    ndarray of the same shape as `x`, dtype float64
        The smoothed signal z.

    Examples
    --------
    >>> ewma(np.array([0.0, 10.0, 10.0]), weight=0.2).tolist()
    [0.0, 2.0, 3.6]
    """
    w = check_fraction(weight, "weight")
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim not in (1, 2):
        raise DataError(f"ewma expects an array of shape (L, M) or (L,). Got shape {arr.shape}.")
    if arr.shape[0] == 0:
        raise DataError("ewma got an empty signal (0 samples); it needs at least one sample.")
    out = np.empty_like(arr)
    out[0] = arr[0]
    keep = 1.0 - w
    # A Python loop over time is fine here: events are < 40 samples and it keeps the
    # recursion exactly as written (scipy.signal.lfilter would need z_0 = x_0 as an
    # initial condition and rounds differently).
    for t in range(1, arr.shape[0]):
        out[t] = w * arr[t] + keep * out[t - 1]
    return out


def fit_standardizer(
    frames: FloatArray,
    *,
    channel_names: Sequence[str] | None = None,
    locate: Callable[[int, int], str] | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Per-channel mean and scale of training frames for the z-score (§V-B).

    A finite outlier too large for float64 statistics (|x| ≳ 1e154 squares to inf) would
    give an infinite scale and map the channel to 0 in every event; that is an error
    naming the channel and the frame (via `locate`), never a silent zero.

    Parameters
    ----------
    frames : ndarray of shape (n_frames, M)
        All training samples stacked (training subjects only).
    channel_names : sequence of str, optional
        Named in the overflow error.
    locate : callable, optional
        Maps (frame index, channel index) to its name in messages ("event 3, sample 5").

    Returns
    -------
    mean : ndarray of shape (M,)
    scale : ndarray of shape (M,)
        The population standard deviation; a constant channel gets scale 1 (as in
        scikit-learn's StandardScaler) so that it maps to 0 instead of NaN.
    """
    frames = np.asarray(frames, dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        mean = frames.mean(axis=0)
        scale = frames.std(axis=0)
    bad = ~(np.isfinite(mean) & np.isfinite(scale))
    if bad.any():
        m = int(np.flatnonzero(bad)[0])
        i = int(np.argmax(np.abs(np.nan_to_num(frames[:, m], nan=0.0, posinf=np.inf))))
        name = f"'{channel_names[m]}'" if channel_names is not None else str(m)
        where = locate(i, m) if locate is not None else f"frame {i} (value {frames[i, m]:.6g})"
        raise DataError(
            f"Channel {name} overflows the z-score at {where}: a value that large squares to "
            "more than float64 holds, which would zero the channel in every event. Remove or "
            "rescale the outlier."
        )
    scale[scale == 0.0] = 1.0
    return mean, scale


def standardize(x: FloatArray, mean: FloatArray, scale: FloatArray) -> FloatArray:
    """(x − mean) / scale per channel, with statistics fitted on training frames.

    Examples
    --------
    >>> standardize(np.array([[1.0], [3.0]]), np.array([2.0]), np.array([0.5])).ravel().tolist()
    [-2.0, 2.0]
    """
    return (np.asarray(x, dtype=np.float64) - mean) / scale
