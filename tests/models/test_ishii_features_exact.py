"""The compiled Ishii descriptor equals its plain numpy definition bit for bit.

`_reference_features` is the column-by-column numpy implementation the descriptor was
first written as (docs/methods.md §8); the compiled one must reproduce every bit of it,
means included (numpy's pairwise summation), on any input.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from cttm.exceptions import ConfigError, DataError
from cttm.models.ishii import IshiiClassifier, ishii_features


def _reference_extrema(x):
    keep = np.r_[True, np.diff(x) != 0]
    v = x[keep]
    if v.size < 3:
        return v[:0]
    slope = np.sign(np.diff(v))
    turns = np.flatnonzero(slope[1:] != slope[:-1]) + 1
    return v[turns]


def _reference_features(Z, sample_rate_hz):
    arr = np.asarray(Z, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[:, None]
    n, m = arr.shape
    seconds = n / float(sample_rate_hz)
    out = np.zeros(3 * m)
    for c in range(m):
        x = arr[:, c]
        out[c] = np.abs(np.diff(x)).mean() if n > 1 else 0.0
        ext = _reference_extrema(x)
        out[m + c] = np.abs(np.diff(ext)).mean() if ext.size >= 2 else x.max() - x.min()
        centred = x - x.mean()
        signs = np.sign(centred[centred != 0])
        crossings = int(np.count_nonzero(signs[1:] != signs[:-1]))
        out[2 * m + c] = crossings / 2.0 / seconds
    return out


def _assert_bits_equal(new, old):
    """Same bits everywhere, except that a NaN's payload is free (NaN where old has NaN)."""
    assert new.shape == old.shape
    nan = np.isnan(old)
    np.testing.assert_array_equal(np.isnan(new), nan)
    np.testing.assert_array_equal(new[~nan].view(np.uint64), old[~nan].view(np.uint64))


def _series(rng, kind, n, m):
    """Columns of one kind: smooth, noisy, plateaued (clipped), quantised or constant."""
    t = np.arange(n)[:, None]
    if kind == "noise":
        Z = rng.standard_normal((n, m)) * 10.0 ** rng.integers(-3, 4, size=m)
    elif kind == "sine":
        Z = np.sin(t * rng.uniform(0.01, 2.0, size=m) + rng.uniform(0, 6, size=m))
    elif kind == "clipped":
        Z = np.clip(rng.standard_normal((n, m)).cumsum(axis=0) / 3, -1.0, 1.0)
    elif kind == "levels":
        Z = rng.integers(-2, 3, size=(n, m)).astype(np.float64) / 2
    else:
        Z = np.repeat(rng.standard_normal((1, m)), n, axis=0)
    return Z


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1),
       n=st.one_of(st.integers(1, 12), st.integers(13, 300), st.integers(300, 3000)),
       m=st.integers(1, 6),
       kinds=st.lists(st.sampled_from(["noise", "sine", "clipped", "levels", "constant"]),
                      min_size=1, max_size=3),
       rate=st.sampled_from([20.0, 1.0, 33.3, 1000.0]))
def test_equals_reference_on_mixed_columns(seed, n, m, kinds, rate):
    rng = np.random.default_rng(seed)
    Z = np.column_stack([_series(rng, kinds[c % len(kinds)], n, 1) for c in range(m)])
    _assert_bits_equal(ishii_features(Z, rate), _reference_features(Z, rate))
    # A strided view (a column slice of a wider array) gives the same bits.
    wide = np.column_stack([Z, Z])[:, ::2]
    _assert_bits_equal(ishii_features(wide, rate), _reference_features(wide, rate))


@settings(max_examples=300, deadline=None)
@given(hnp.arrays(np.float64, st.tuples(st.integers(1, 40), st.integers(1, 4)),
                  elements=st.floats(allow_nan=True, allow_infinity=True, width=64)))
def test_equals_reference_on_any_floats(Z):
    with np.errstate(all="ignore"):
        old = _reference_features(Z, 20.0)
    _assert_bits_equal(ishii_features(Z, 20.0), old)


def test_one_to_three_samples_and_one_dimensional_input():
    rng = np.random.default_rng(3)
    for n in (1, 2, 3):
        for Z in (rng.standard_normal((n, 4)), np.zeros((n, 2)), np.array([[1.0], [1.0],
                                                                            [2.0]])[:n]):
            _assert_bits_equal(ishii_features(Z, 20.0), _reference_features(Z, 20.0))
    x = rng.standard_normal(50)
    _assert_bits_equal(ishii_features(x, 20.0), _reference_features(x, 20.0))


def test_bad_input_is_refused():
    with pytest.raises(DataError, match="L >= 1"):
        ishii_features(np.zeros((0, 3)), 20.0)
    with pytest.raises(ConfigError, match="sample_rate_hz"):
        ishii_features(np.zeros((4, 3)), 0.0)


def test_the_classifier_descriptors_equal_the_reference_per_event():
    rng = np.random.default_rng(0)
    y = np.array([0, 1] * 12)
    X = [rng.normal(size=(int(rng.integers(3, 60)), 3)) + label for label in y]
    clf = IshiiClassifier(taus=(0.3, 1.0), n_features=2, grid=((0,), (-1,)), inner_folds=2,
                          random_state=0).fit(X, y, np.arange(24) % 3)
    encoded = clf.feature_extractor_.transform(X)
    lo, hi = clf.clip_mean_ - clf.clip_scale_, clf.clip_mean_ + clf.clip_scale_
    old = np.vstack([_reference_features((np.clip(z, lo, hi) - clf.clip_mean_)
                                         / clf.clip_scale_, clf.sample_rate_hz)
                     for z in encoded])
    _assert_bits_equal(clf.transform_descriptors(X), old)
