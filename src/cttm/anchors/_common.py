"""What the anchor methods share: their input encoding and the one resampling rule.

The anchors' libraries take equal-length series, (n, C, m) for aeon and (n, m, C) for
tslearn, while cttm's events (and so their τ-prefixes) may differ in length. Each series is
put on a grid of m points by sample-and-hold, ``point j = sample ⌊j·n / m⌋`` (j = 0 … m−1)
of its n samples: every point is a sample of the series itself, in order, and a prefix's
points read only the prefix. A whole event goes on Q points and its τ-prefix on
m_τ = max(1, ⌈τ·Q − 1e-9⌉) points (cttm's prefix rule on the grid), where Q is fixed at fit
from the training events. The first m_τ points of an event's Q points read only samples
before its τ cut (⌊j·L / Q⌋ < τ·L ≤ n_τ for j < m_τ), so an early classifier that
truncates the Q points itself (TEASER, tslearn) never sees a sample after the cut; when
every event has Q samples, the grid is the event itself.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from cttm._prefix import prefix_length
from cttm._types import FloatArray
from cttm.config import FeatureConfig, PreprocessConfig
from cttm.exceptions import ConfigError
from cttm.models._common import make_feature_extractor

__all__ = ["grid_lengths", "identity_extractor", "resample", "series_length", "stack_series"]


def identity_extractor(preprocess: PreprocessConfig | None, channel_names: Sequence[str] | None,
                       n_channels: int) -> Any:
    """prefix-lr's encoding: every raw channel after EWMA and the training z-score.

    The identity encoding of each channel (no filter, no selection); it is causal, so the
    encoding of a cut prefix is the cut of the event's encoding.
    """
    names = (list(channel_names) if channel_names is not None
             else [f"ch{i}" for i in range(n_channels)])
    identity = FeatureConfig(filters=("identity",),
                             fixed_features=tuple(f"{n}_identity" for n in names))
    return make_feature_extractor(preprocess, identity, None, channel_names)


def resample(Z: FloatArray, m: int) -> FloatArray:
    """Series `Z` (n, C) on m points by sample-and-hold: row j is ``Z[⌊j·n / m⌋]``.

    >>> resample(np.arange(3.0)[:, None], 6)[:, 0].tolist()
    [0.0, 0.0, 1.0, 1.0, 2.0, 2.0]
    >>> resample(np.arange(4.0)[:, None], 2)[:, 0].tolist()
    [0.0, 2.0]
    """
    n = Z.shape[0]
    return Z[(np.arange(m, dtype=np.int64) * n) // m]


def grid_lengths(taus: Sequence[float] | np.ndarray, n_points: int) -> np.ndarray:
    """m_τ = max(1, ⌈τ·Q − 1e-9⌉) of every τ on a grid of Q points."""
    return np.array([prefix_length(n_points, float(t)) for t in taus], dtype=np.int64)


def series_length(parameter: Any, lengths: Sequence[int], taus: np.ndarray,
                  min_points: int = 1) -> int:
    """Q: the `n_timepoints` parameter, or the longest training event (None).

    With None, Q also grows until the first τ has `min_points` points on the grid (TEASER
    classifies no prefix shorter than 3 points).
    """
    if parameter is None:
        longest = int(max(lengths))
        return max(longest, math.ceil(min_points / float(taus[0]) - 1e-9))
    if isinstance(parameter, bool) or not isinstance(parameter, int | np.integer) \
            or parameter < 1:
        raise ConfigError(f"The 'n_timepoints' parameter must be an int >= 1 or None. Got "
                          f"{parameter!r}.")
    q = int(parameter)
    if prefix_length(q, float(taus[0])) < min_points:
        raise ConfigError(f"The 'n_timepoints' parameter ({q}) gives τ = {taus[0]:g} only "
                          f"{prefix_length(q, float(taus[0]))} point(s); this method needs "
                          f"{min_points}. Use n_timepoints >= "
                          f"{math.ceil(min_points / float(taus[0]) - 1e-9)} or None.")
    return q


def stack_series(series: Sequence[FloatArray], m: int, *, channels_first: bool = True
                 ) -> FloatArray:
    """Every series on m points, stacked: (n, C, m), or (n, m, C) with channels_first=False."""
    out = np.stack([resample(np.asarray(z, dtype=np.float64), m) for z in series])
    return np.ascontiguousarray(out.transpose(0, 2, 1)) if channels_first else out
