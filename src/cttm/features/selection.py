"""χ² ranking and selection of encodings against turn labels (§V-B, Table I; Morency 2008).

Each encoding (a column of frames) is binarised — by an exact 1-D 2-means split (default)
or at its median — and tested against the frame-level labels (every frame carries its
event's label) with a 2×2 Pearson χ² test of independence, without continuity correction.
Encodings are ranked by the statistic, ties broken by name, and the top m kept.

Why an exact 2-means instead of scikit-learn's KMeans: KMeans uses random (k-means++)
initialisation and Lloyd iterations, which can stop at a local optimum and depend on the
seed and on frame order. In one dimension the optimal 2-means partition is a threshold on
the sorted values, so scanning every split between distinct values and taking the one with
the smallest within-cluster sum of squares gives the global optimum, deterministically and
independently of the order of events.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from cttm._types import BoolArray, FloatArray, IntArray
from cttm._validation import check_choice
from cttm.exceptions import DataError
from cttm.features.filterbank import split_encoding_name

__all__ = [
    "PAPER_TABLE_I_FEATURES",
    "PAPER_TABLE_I_CHI2",
    "binarize_two_means",
    "binarize_median",
    "chi2_statistic",
    "chi2_scores",
    "rank_encodings",
]

# Table I of the paper, in rank order. Row 10 is printed as "Myo.acceleration_y + gabor1",
# a duplicate of row 9; it must be gabor2 (the other rows come in identity/gabor1/gabor2
# groups per channel). Channel names are the paper's: a dataset may spell them differently
# (e.g. Myo orientation roll vs "Myo.orientation_x").
PAPER_TABLE_I_FEATURES: tuple[str, ...] = (
    "Epoc.gyro_y_identity",
    "Epoc.gyro_y_gabor1",
    "Epoc.gyro_y_gabor2",
    "Kinect.audioConfidence_gabor1",
    "Kinect.audioConfidence_identity",
    "Kinect.audioConfidence_gabor2",
    "Myo.orientation_x_gabor1",
    "Myo.orientation_x_gabor2",
    "Myo.acceleration_y_gabor1",
    "Myo.acceleration_y_gabor2",
)
PAPER_TABLE_I_CHI2: tuple[float, ...] = (
    1479.2, 1456.6, 1430.9, 1424.7, 1408.5, 1388.0, 990.3, 975.9, 975.1, 971.1,
)  # fmt: skip

BINNINGS = ("kmeans", "quantile")


def binarize_two_means(values: FloatArray) -> BoolArray:
    """Exact 1-D 2-means: True for frames in the upper cluster.

    The split minimises the within-cluster sum of squares over all thresholds between
    distinct sorted values (equivalently maximises S_l²/n_l + S_r²/n_r of the centred
    values); the first optimum in sorted order wins. A constant input has no split and
    gives all False.

    Parameters
    ----------
    values : ndarray of shape (n_frames,)

    Returns
    -------
    ndarray of bool, shape (n_frames,)

    Examples
    --------
    >>> binarize_two_means(np.array([0.0, 10.0, 1.0, 9.0, 2.0])).tolist()
    [False, True, False, True, False]
    """
    v = np.asarray(values, dtype=np.float64).ravel()
    n = v.size
    if n < 2:
        return np.zeros(n, dtype=bool)
    s = np.sort(v)
    boundary = np.flatnonzero(s[1:] > s[:-1]) + 1  # split before index i: left = s[:i]
    if boundary.size == 0:
        return np.zeros(n, dtype=bool)
    centred = s - s.mean()
    csum = np.cumsum(centred)
    total = csum[-1]
    n_left = boundary.astype(np.float64)
    s_left = csum[boundary - 1]
    gain = s_left**2 / n_left + (total - s_left) ** 2 / (n - n_left)
    best = boundary[int(np.argmax(gain))]
    return v >= s[best]


def binarize_median(values: FloatArray) -> BoolArray:
    """Median split: True above the median (at or above it when nothing lies above).

    Examples
    --------
    >>> binarize_median(np.array([3.0, 1.0, 2.0, 4.0])).tolist()
    [True, False, False, True]
    """
    v = np.asarray(values, dtype=np.float64).ravel()
    if v.size == 0:
        return np.zeros(0, dtype=bool)
    med = np.median(v)
    upper = v > med
    if not upper.any():
        upper = v >= med
        if upper.all():
            return np.zeros(v.size, dtype=bool)
    return upper


def chi2_statistic(binary: BoolArray, labels: IntArray) -> float:
    """Pearson χ² of the 2×2 table (binary value × label), no continuity correction.

    Equals ``scipy.stats.chi2_contingency(table, correction=False)[0]``; a table with an
    empty row or column (a constant encoding, or one class only) gives 0: no evidence.

    Examples
    --------
    >>> chi2_statistic(np.array([True, True, False, False]), np.array([1, 1, 0, 0]))
    4.0
    """
    b = np.asarray(binary, dtype=bool).ravel()
    y = np.asarray(labels).ravel() == 1
    n = b.size
    a11 = float(np.count_nonzero(b & y))
    a10 = float(np.count_nonzero(b & ~y))
    a01 = float(np.count_nonzero(~b & y))
    a00 = float(n) - a11 - a10 - a01
    return _chi2_from_counts(a11, a10, a01, a00)


def _chi2_from_counts(a11: Any, a10: Any, a01: Any, a00: Any) -> Any:
    a11, a10, a01, a00 = (np.asarray(c, dtype=np.float64) for c in (a11, a10, a01, a00))
    n = a11 + a10 + a01 + a00
    margins = (a11 + a10) * (a01 + a00) * (a11 + a01) * (a10 + a00)
    with np.errstate(divide="ignore", invalid="ignore"):
        chi2 = n * (a11 * a00 - a10 * a01) ** 2 / margins
    chi2 = np.where(margins > 0, chi2, 0.0)
    return float(chi2) if chi2.ndim == 0 else chi2


def chi2_scores(encodings: FloatArray, labels: IntArray, *, binning: str = "kmeans") -> FloatArray:
    """χ² statistic of every encoding (column) against frame labels.

    Parameters
    ----------
    encodings : ndarray of shape (n_frames, E)
        Training frames of all encodings.
    labels : ndarray of int, shape (n_frames,)
        The label (1 = give, 0 = keep) of each frame's event.
    binning : {"kmeans", "quantile"}
        Exact 2-means split or median split.

    Returns
    -------
    ndarray of shape (E,)
    """
    check_choice(binning, "binning", BINNINGS)
    enc = np.asarray(encodings, dtype=np.float64)
    y = np.asarray(labels).ravel()
    if enc.ndim != 2 or enc.shape[0] != y.size:
        raise DataError(
            f"encodings must have shape (n_frames, E) with one label per frame. Got "
            f"{enc.shape} and {y.size} labels."
        )
    binarize = binarize_two_means if binning == "kmeans" else binarize_median
    give = y == 1
    # Counted column by column (a column-major `encodings` is read without copies).
    upper = np.zeros(enc.shape[1], dtype=np.int64)
    a11 = np.zeros(enc.shape[1], dtype=np.int64)
    for e in range(enc.shape[1]):
        binary = binarize(enc[:, e])
        upper[e] = np.count_nonzero(binary)
        a11[e] = np.count_nonzero(binary & give)
    a10 = upper - a11
    a01 = np.count_nonzero(give) - a11
    a00 = y.size - a11 - a10 - a01
    return np.atleast_1d(_chi2_from_counts(a11, a10, a01, a00))


def rank_encodings(
    encodings: FloatArray,
    labels: IntArray,
    names: Sequence[str],
    *,
    binning: str = "kmeans",
) -> Any:
    """The χ² ranking table of all encodings, best first (the paper's Table I, extended).

    Parameters
    ----------
    encodings : ndarray of shape (n_frames, E)
    labels : ndarray of int, shape (n_frames,)
        Frame-level labels: each frame carries its event's label.
    names : sequence of str, length E
        Encoding names ``<channel>_<filter>``.
    binning : {"kmeans", "quantile"}

    Returns
    -------
    pandas.DataFrame
        Columns ``rank`` (1-based), ``name``, ``channel``, ``filter``, ``chi2``; one row per
        encoding, sorted by χ² descending, ties by name ascending.

    Examples
    --------
    >>> enc = np.array([[0.0, 5.0], [0.1, 5.0], [1.0, 5.0], [1.1, 5.0]])
    >>> table = rank_encodings(enc, np.array([0, 0, 1, 1]), ["a_identity", "a_sobel"])
    >>> table[["name", "chi2"]].values.tolist()
    [['a_identity', 4.0], ['a_sobel', 0.0]]
    """
    import pandas as pd

    names = [str(n) for n in names]
    enc = np.asarray(encodings, dtype=np.float64)
    if enc.ndim != 2 or enc.shape[1] != len(names):
        raise DataError(
            f"names has {len(names)} entries but encodings has shape {enc.shape}; give one "
            "name per column."
        )
    chi2 = chi2_scores(enc, labels, binning=binning)
    order = sorted(range(len(names)), key=lambda e: (-chi2[e], names[e]))
    parts = [split_encoding_name(names[e]) for e in order]
    return pd.DataFrame(
        {
            "rank": np.arange(1, len(order) + 1),
            "name": [names[e] for e in order],
            "channel": [p[0] for p in parts],
            "filter": [p[1] for p in parts],
            "chi2": chi2[order],
        }
    )
