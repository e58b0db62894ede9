"""FeatureExtractor: fitted state, z-score from training data, selection options, bad input."""

import copy

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.base import clone

from cttm.config import FeatureConfig, PreprocessConfig
from cttm.exceptions import ConfigError, DataError, NotFittedError
from cttm.features import FILTER_NAMES, PAPER_TABLE_I_FEATURES, FeatureExtractor, ewma

NO_SMOOTHING = PreprocessConfig(ewma_weight=1.0)


def _events(seed=0, n=24, m=4):
    """Channel 1 carries the label as a level shift; the others are noise."""
    rng = np.random.default_rng(seed)
    y = np.array([0, 1] * (n // 2))
    X = []
    for label in y:
        x = rng.normal(size=(int(rng.integers(5, 20)), m))
        x[:, min(1, m - 1)] += 3.0 * label
        X.append(x)
    return X, y


def test_fit_selects_the_informative_channel_and_exposes_the_ranking():
    X, y = _events()
    fe = FeatureExtractor(features=FeatureConfig(n_selected=3),
                          channel_names=["a", "cue", "c", "d"]).fit(X, y)
    assert fe.n_channels_in_ == fe.n_features_in_ == 4
    assert fe.feature_names_in_.tolist() == ["a", "cue", "c", "d"]
    assert len(fe.encoding_names_) == 24
    assert isinstance(fe.ranking_, pd.DataFrame) and len(fe.ranking_) == 24
    assert fe.ranking_.iloc[0]["channel"] == "cue"
    assert fe.selected_names_ == fe.ranking_["name"].iloc[:3].tolist()
    assert fe.get_feature_names_out().tolist() == fe.selected_names_
    Z = fe.transform(X)
    assert [z.shape for z in Z] == [(x.shape[0], 3) for x in X]


def test_default_channel_names_and_ten_encodings():
    X, y = _events(m=3)
    fe = FeatureExtractor().fit(X, y)
    assert fe.feature_names_in_.tolist() == ["ch0", "ch1", "ch2"]
    assert fe.encoding_names_[:2] == ["ch0_identity", "ch0_sobel"]
    assert len(fe.selected_names_) == 10


def test_transform_uses_training_statistics():
    X, y = _events()
    fixed = FeatureConfig(fixed_features=("ch0_identity", "ch2_identity"))
    fe = FeatureExtractor(preprocess=NO_SMOOTHING, features=fixed).fit(X, y)
    frames = np.concatenate(X)
    np.testing.assert_allclose(fe.mean_, frames.mean(axis=0))
    np.testing.assert_allclose(fe.scale_, frames.std(axis=0))
    test = np.full((3, 4), 10.0)  # far from the training mean: a test z-score would be 0
    out = fe.transform([test])[0]
    expected = (10.0 - frames.mean(axis=0)[[0, 2]]) / frames.std(axis=0)[[0, 2]]
    np.testing.assert_allclose(out, np.tile(expected, (3, 1)))


def test_ewma_runs_before_the_z_score():
    X, y = _events()
    fe = FeatureExtractor(features=FeatureConfig(fixed_features=("ch3_identity",))).fit(X, y)
    smoothed = np.concatenate([ewma(x, 0.2) for x in X])
    np.testing.assert_allclose(fe.mean_[3], smoothed[:, 3].mean())
    np.testing.assert_allclose(fe.transform(X[:1])[0][:, 0],
                               (ewma(X[0], 0.2)[:, 3] - fe.mean_[3]) / fe.scale_[3])


def test_standardize_false_keeps_the_scale():
    X, y = _events()
    pre = PreprocessConfig(ewma_weight=1.0, standardize=False)
    fe = FeatureExtractor(pre, FeatureConfig(fixed_features=("ch1_identity",))).fit(X, y)
    np.testing.assert_array_equal(fe.transform(X[:1])[0][:, 0], X[0][:, 1])


def test_fixed_features_keep_their_order_and_need_no_labels():
    X, _ = _events()
    fixed = ("ch2_gabor2", "ch0_identity")
    fe = FeatureExtractor(features=FeatureConfig(fixed_features=fixed)).fit(X)
    assert fe.selected_names_ == list(fixed)
    assert fe.ranking_ is None


def test_paper_list_on_paper_channel_names():
    channels = ["Epoc.gyro_y", "Kinect.audioConfidence", "Myo.orientation_x",
                "Myo.acceleration_y"]
    X, y = _events()
    fe = FeatureExtractor(features=FeatureConfig(fixed_features=PAPER_TABLE_I_FEATURES),
                          channel_names=channels).fit(X, y)
    assert fe.selected_names_ == list(PAPER_TABLE_I_FEATURES)
    assert fe.transform(X[:1])[0].shape[1] == 10


def test_unknown_fixed_feature_is_named_with_a_suggestion():
    X, y = _events()
    fe = FeatureExtractor(features=FeatureConfig(fixed_features=("ch1_gabor3", "ch1_sobel")))
    with pytest.raises(ConfigError, match=r"'ch1_gabor3' \(did you mean 'ch1_gabor\d'\?\)"):
        fe.fit(X, y)


def test_ranking_is_stable_under_event_permutation():
    X, y = _events(seed=1)
    a = FeatureExtractor().fit(X, y)
    perm = np.random.default_rng(0).permutation(len(X))
    b = FeatureExtractor().fit([X[i] for i in perm], y[perm])
    assert a.ranking_["name"].tolist() == b.ranking_["name"].tolist()
    np.testing.assert_allclose(a.ranking_["chi2"], b.ranking_["chi2"], rtol=1e-12)
    assert a.selected_names_ == b.selected_names_


def test_quantile_binning_and_causal_alignment_options_run_through():
    X, y = _events()
    cfg = FeatureConfig(binning="quantile", filter_alignment="causal", n_selected=2)
    fe = FeatureExtractor(features=cfg).fit(X, y)
    assert fe.ranking_.iloc[0]["channel"] == "ch1"
    assert fe.transform(X[:1])[0].shape == (X[0].shape[0], 2)


def test_fit_is_deterministic_and_clone_keeps_parameters():
    X, y = _events()
    cfg = FeatureConfig(n_selected=5)
    fe = FeatureExtractor(features=cfg)
    assert clone(fe).get_params()["features"] == cfg
    a, b = fe.fit(X, y).selected_names_, clone(fe).fit(X, y).selected_names_
    assert a == b


def test_fitted_state_does_not_depend_on_what_is_transformed():
    X, y = _events()
    train, other = X[:16], X[16:]
    fe = FeatureExtractor().fit(train, y[:16])
    state = copy.deepcopy(fe.__dict__)
    mixed = fe.transform(other + train)
    for key, value in state.items():
        if isinstance(value, pd.DataFrame):
            pd.testing.assert_frame_equal(value, fe.__dict__[key])
        else:
            np.testing.assert_array_equal(np.asarray(value, dtype=object),
                                          np.asarray(fe.__dict__[key], dtype=object))
    alone = fe.transform(train)
    for got, want in zip(mixed[len(other):], alone, strict=True):
        np.testing.assert_array_equal(got, want)
    # ... and fitting on the same subjects again gives the same state.
    again = FeatureExtractor().fit(train, y[:16])
    np.testing.assert_array_equal(again.mean_, fe.mean_)
    assert again.selected_names_ == fe.selected_names_


# -- bad input: each a clear error naming what is wrong --------------------------------------
def test_unfitted_use():
    with pytest.raises(NotFittedError, match="This FeatureExtractor instance is not fitted yet"):
        FeatureExtractor().transform([np.zeros((3, 2))])


def test_wrong_channel_count_at_transform():
    X, y = _events()
    fe = FeatureExtractor().fit(X, y)
    bad = [X[0], np.zeros((4, 3))]
    with pytest.raises(DataError, match=r"Event 1 has 3 channels but the model was fitted on 4 "
                                        r"\(X has 3 "
                                        r"features, but FeatureExtractor is expecting 4 features "
                                        r"as input\)\. Did you apply the same FeatureExtractor\?"):
        fe.transform(bad)


def test_nan_is_named_with_its_position():
    X, y = _events()
    X[2] = X[2].copy()
    X[2][1, 3] = np.nan
    with pytest.raises(DataError, match=r"Event 2 contains NaN at sample 1, channel 3"):
        FeatureExtractor().fit(X, y)


def test_empty_event():
    X, y = _events()
    fe = FeatureExtractor().fit(X, y)
    with pytest.raises(DataError, match=r"Event 0 is empty \(0 samples\)"):
        fe.transform([np.zeros((0, 4))])


def test_other_bad_fits():
    X, y = _events(m=1)
    with pytest.raises(DataError, match="y is required"):
        FeatureExtractor().fit(X)
    with pytest.raises(DataError, match="y holds only class 1"):
        FeatureExtractor(features=FeatureConfig(n_selected=1)).fit(X, np.ones(len(X), int))
    with pytest.raises(ConfigError, match=r"'n_selected' parameter \(10\) exceeds the 6 "):
        FeatureExtractor().fit(X, y)
    with pytest.raises(DataError, match="channel_names has 2 names but X has 1 channels"):
        FeatureExtractor(channel_names=["a", "b"]).fit(X, y)
    with pytest.raises(DataError, match="y has 3 labels but there are 24 events"):
        FeatureExtractor().fit(X, [0, 1, 0])
    with pytest.raises(ConfigError, match="'features' parameter must be a FeatureConfig"):
        FeatureExtractor(features={"n_selected": 3}).fit(X, y)


def test_all_filters_are_used_by_default():
    X, y = _events(m=1)
    fe = FeatureExtractor(features=FeatureConfig(n_selected=6)).fit(X, y)
    assert sorted(fe.ranking_["filter"]) == sorted(FILTER_NAMES)


# -- fit_prefixes: the pooled τ-prefix fit, bit for bit ----------------------------------
def _pooled_fit_oracle(X, y, taus, pre, feat):
    """The pooled-prefix fit as it was computed before `fit_prefixes`: every prefix
    smoothed, z-scored and filtered on its own, frames stacked, χ² counted on the stack."""
    from cttm._prefix import truncate_events
    from cttm.features.filterbank import filter_bank
    from cttm.features.selection import _chi2_from_counts, binarize_median, binarize_two_means
    from cttm.features.smoothing import fit_standardizer, standardize

    pooled = [p for tau in taus for p in truncate_events(X, tau)]
    labels = np.tile(y, len(taus))
    smoothed = [ewma(p, pre.ewma_weight) for p in pooled]
    if pre.standardize:
        mean, scale = fit_standardizer(np.concatenate(smoothed, axis=0))
    else:
        mean, scale = np.zeros(X[0].shape[1]), np.ones(X[0].shape[1])
    enc = np.concatenate([filter_bank(standardize(x, mean, scale), feat.filters,
                                      alignment=feat.filter_alignment) for x in smoothed])
    frame_y = np.repeat(labels, [p.shape[0] for p in pooled])
    binarize = binarize_two_means if feat.binning == "kmeans" else binarize_median
    binary = np.column_stack([binarize(enc[:, e]) for e in range(enc.shape[1])])
    give = (frame_y == 1)[:, None]
    a11 = np.count_nonzero(binary & give, axis=0)
    a10 = np.count_nonzero(binary & ~give, axis=0)
    a01 = np.count_nonzero(~binary & give, axis=0)
    chi2 = _chi2_from_counts(a11, a10, a01, frame_y.size - a11 - a10 - a01)
    return mean, scale, chi2


@settings(max_examples=40, deadline=None)
@given(lengths=st.lists(st.integers(1, 30), min_size=2, max_size=8),
       taus=st.lists(st.sampled_from([0.05, 0.1, 0.2, 0.35, 0.5, 0.7, 0.9, 1.0]), min_size=1,
                     max_size=5, unique=True).map(sorted),
       filters=st.sampled_from([FILTER_NAMES, ("identity",), ("sobel", "identity"),
                                ("canny", "identity")]),
       alignment=st.sampled_from(["centred", "causal"]),
       binning=st.sampled_from(["kmeans", "quantile"]),
       weight=st.sampled_from([0.2, 1.0]), z_score=st.booleans(), seed=st.integers(0, 99))
def test_fit_prefixes_equals_the_fit_on_pooled_prefixes_bit_for_bit(
        lengths, taus, filters, alignment, binning, weight, z_score, seed):
    from cttm._prefix import truncate_events

    rng = np.random.default_rng(seed)
    X = [rng.normal(size=(n, 3)) + (k % 2) for k, n in enumerate(lengths)]
    y = np.arange(len(X)) % 2
    pre = PreprocessConfig(ewma_weight=weight, standardize=z_score)
    feat = FeatureConfig(n_selected=2, filters=filters, filter_alignment=alignment,
                         binning=binning)
    fast = FeatureExtractor(pre, feat).fit_prefixes(X, y, taus)
    pooled = FeatureExtractor(pre, feat).fit(
        [p for tau in taus for p in truncate_events(X, tau)], np.tile(y, len(taus)))
    mean, scale, chi2 = _pooled_fit_oracle(X, y, taus, pre, feat)
    for got in (fast, pooled):
        assert got.mean_.tobytes() == mean.tobytes()
        assert got.scale_.tobytes() == scale.tobytes()
        by_name = dict(zip(got.ranking_["name"], got.ranking_["chi2"], strict=True))
        assert np.array([by_name[n] for n in got.encoding_names_]).tobytes() == \
            np.asarray(chi2, dtype=np.float64).tobytes()
    assert fast.selected_names_ == pooled.selected_names_
    pd.testing.assert_frame_equal(fast.ranking_, pooled.ranking_)


def test_fit_prefixes_checks_its_taus_and_names_the_event_of_an_overflow():
    X, y = _events()
    with pytest.raises(ConfigError, match="tau"):
        FeatureExtractor().fit_prefixes(X, y, [0.0])
    X[3][0, 2] = 1e300
    with pytest.raises(DataError, match="event 3, sample 0"):
        FeatureExtractor().fit_prefixes(X, y, [0.5, 1.0])
