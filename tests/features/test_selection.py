"""χ² ranking (§V-B, Table I): exact 2-means, median split, Pearson χ², deterministic order."""

import itertools

import numpy as np
import pytest
from scipy.stats import chi2_contingency
from sklearn.cluster import KMeans

from cttm.features import (
    PAPER_TABLE_I_FEATURES,
    binarize_median,
    binarize_two_means,
    chi2_scores,
    chi2_statistic,
    rank_encodings,
    split_encoding_name,
)


def _brute_force_two_means(v):
    """Smallest within-cluster SS over every threshold between distinct sorted values."""
    s = np.unique(v)
    best, best_ss = None, np.inf
    for thr in s[1:]:
        lo, hi = v[v < thr], v[v >= thr]
        ss = ((lo - lo.mean()) ** 2).sum() + ((hi - hi.mean()) ** 2).sum()
        if ss < best_ss - 1e-12:
            best, best_ss = thr, ss
    return v >= best


def test_two_means_is_the_global_optimum():
    rng = np.random.default_rng(3)
    for _ in range(20):
        v = np.concatenate([rng.normal(0, 1, 30), rng.normal(rng.uniform(0, 4), 1, 20)])
        np.testing.assert_array_equal(binarize_two_means(v), _brute_force_two_means(v))


def test_two_means_agrees_with_kmeans_on_separated_clusters():
    rng = np.random.default_rng(4)
    v = np.concatenate([rng.normal(0, 0.3, 50), rng.normal(5, 0.3, 40)])
    labels = KMeans(n_clusters=2, n_init=10, random_state=0).fit_predict(v[:, None])
    upper = labels == labels[np.argmax(v)]
    np.testing.assert_array_equal(binarize_two_means(v), upper)


def test_two_means_is_independent_of_frame_order_and_handles_ties_and_constants():
    v = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 5.0, 5.0, 5.0])
    b = binarize_two_means(v)
    perm = np.random.default_rng(5).permutation(v.size)
    np.testing.assert_array_equal(binarize_two_means(v[perm]), b[perm])
    assert len({bool(x) for x in b[v == 1.0]}) == 1  # equal values never split
    assert not binarize_two_means(np.full(5, 2.0)).any()


def test_median_split():
    assert binarize_median(np.array([1.0, 2.0, 3.0, 4.0, 5.0])).tolist() == [
        False, False, False, True, True]
    # Most values at the median: the split falls at it rather than giving one class.
    assert binarize_median(np.array([0.0, 1.0, 1.0, 1.0])).tolist() == [False, True, True, True]
    assert not binarize_median(np.zeros(4)).any()


def test_chi2_equals_scipy_without_correction():
    rng = np.random.default_rng(6)
    y = rng.integers(0, 2, 400)
    enc = rng.normal(size=400) + 0.8 * y
    b = binarize_two_means(enc)
    table = np.array([[np.sum(b & (y == 1)), np.sum(b & (y == 0))],
                      [np.sum(~b & (y == 1)), np.sum(~b & (y == 0))]])
    expected = chi2_contingency(table, correction=False)[0]
    assert chi2_statistic(b, y) == pytest.approx(expected, rel=1e-12)
    assert chi2_scores(enc[:, None], y)[0] == pytest.approx(expected, rel=1e-12)


def test_chi2_of_degenerate_tables_is_zero():
    assert chi2_statistic(np.zeros(4, bool), np.array([0, 1, 0, 1])) == 0.0
    assert chi2_statistic(np.array([True, False]), np.array([1, 1])) == 0.0


def test_ranking_table_sorted_by_chi2_then_name():
    y = np.array([0, 0, 1, 1] * 5)
    informative = y + 0.01 * np.arange(20)
    enc = np.column_stack([np.zeros(20), informative, informative, np.ones(20)])
    names = ["b_identity", "z_sobel", "a_gabor1", "a_identity"]
    table = rank_encodings(enc, y, names)
    assert list(table.columns) == ["rank", "name", "channel", "filter", "chi2"]
    # Two tied informative encodings first, by name; then two tied zeros, by name.
    assert table["name"].tolist() == ["a_gabor1", "z_sobel", "a_identity", "b_identity"]
    assert table["rank"].tolist() == [1, 2, 3, 4]
    assert table["chi2"].tolist()[:2] == [20.0, 20.0]
    assert table.iloc[0][["channel", "filter"]].tolist() == ["a", "gabor1"]


def test_quantile_binning_option():
    y = np.array([0] * 10 + [1] * 10)
    enc = np.concatenate([np.linspace(0, 1, 10), np.linspace(2, 3, 10)])[:, None]
    assert chi2_scores(enc, y, binning="quantile")[0] == pytest.approx(20.0)


def test_paper_table_i_list_has_the_typo_corrected():
    assert len(PAPER_TABLE_I_FEATURES) == 10 == len(set(PAPER_TABLE_I_FEATURES))
    assert PAPER_TABLE_I_FEATURES[9] == "Myo.acceleration_y_gabor2"
    channels = [split_encoding_name(n)[0] for n in PAPER_TABLE_I_FEATURES]
    assert [c for c, _ in itertools.groupby(channels)] == [
        "Epoc.gyro_y", "Kinect.audioConfidence", "Myo.orientation_x", "Myo.acceleration_y"]
