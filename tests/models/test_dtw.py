"""DTW-kNN: the distance kernel against hand computation and tslearn, and the estimator contract."""

import copy

import numpy as np
import pytest
from sklearn.base import clone
from toy import bump_events

from cttm._prefix import prefix_length
from cttm.config import FeatureConfig
from cttm.exceptions import ConfigError, DataError, NotFittedError
from cttm.features import FeatureExtractor
from cttm.models.dtw import DTWClassifier, dtw_distance


def _bump_events(seed=0, n=24, m=4, bump=3.0):
    return bump_events(seed, n, m, bump)


# -- the distance ------------------------------------------------------------------------
def test_hand_computed_one_dimensional_distance():
    # a = 0 1 2, b = 0 2: best path (0,0) (1,0) (2,1) costs 0 + 1 + 0.
    assert dtw_distance([0.0, 1.0, 2.0], [0.0, 2.0]) == 1.0
    # A repeated sample is absorbed for free by warping.
    assert dtw_distance([1.0, 2.0, 3.0], [1.0, 2.0, 2.0, 3.0]) == 0.0
    # Single samples: the local cost only.
    assert dtw_distance([5.0], [2.0]) == 3.0
    # 1 vs 3 samples: every cell of the only row is on the path.
    assert dtw_distance([0.0], [1.0, -2.0, 3.0]) == 6.0


def test_hand_computed_multidimensional_distance_uses_the_one_norm_over_dimensions():
    a = np.array([[0.0, 0.0], [1.0, 3.0]])
    b = np.array([[1.0, 1.0]])
    # Cells (0,0): |0-1| + |0-1| = 2; (1,0): |1-1| + |3-1| = 2; one path through both.
    assert dtw_distance(a, b) == 4.0
    # One shared path for all dimensions (ten Holt), not one path per dimension:
    # per-dimension DTW would give 0 here, the shared path cannot.
    a = np.array([[0.0, 1.0], [1.0, 0.0]])
    b = np.array([[0.0, 0.0], [1.0, 1.0]])
    assert dtw_distance(a, b) == 2.0


def test_normalisation_options():
    a, b = [0.0, 1.0, 2.0], [0.0, 2.0]  # cost 1, path of 3 cells
    assert dtw_distance(a, b, normalize="path") == pytest.approx(1.0 / 3)
    assert dtw_distance(a, b, normalize="n+m") == pytest.approx(1.0 / 5)
    with pytest.raises(ConfigError, match="'normalize' parameter must be one of"):
        dtw_distance(a, b, normalize="mean")


def test_agrees_with_tslearn_cityblock_on_random_series():
    metrics = pytest.importorskip("tslearn.metrics")
    rng = np.random.default_rng(1)
    for _ in range(30):
        a = rng.normal(size=(int(rng.integers(1, 25)), 4))
        b = rng.normal(size=(int(rng.integers(1, 25)), 4))
        # tslearn's dtw_path_from_metric returns the plain sum of metric costs on the path.
        _, expected = metrics.dtw_path_from_metric(a, b, metric="cityblock")
        assert dtw_distance(a, b) == pytest.approx(expected, rel=1e-12)
        for radius in (0, 2):
            _, banded = metrics.dtw_path_from_metric(
                a, b, metric="cityblock", global_constraint="sakoe_chiba",
                sakoe_chiba_radius=radius)
            assert dtw_distance(a, b, window=radius) == pytest.approx(banded, rel=1e-12)


def test_a_tight_window_can_only_raise_the_distance():
    rng = np.random.default_rng(2)
    a, b = rng.normal(size=(30, 2)), rng.normal(size=(30, 2))
    free, band, diagonal = (dtw_distance(a, b, window=w) for w in (None, 3, 0))
    assert free <= band <= diagonal
    assert diagonal == pytest.approx(np.abs(a - b).sum())  # radius 0 = lock-step
    assert free < diagonal
    assert dtw_distance(a, b, window=1.0) == free


def test_symmetry_and_identity():
    rng = np.random.default_rng(3)
    for _ in range(10):
        a = rng.normal(size=(int(rng.integers(1, 20)), 3))
        b = rng.normal(size=(int(rng.integers(1, 20)), 3))
        assert dtw_distance(a, a) == 0.0
        assert dtw_distance(a, b) == pytest.approx(dtw_distance(b, a), rel=1e-12)
        assert dtw_distance(a, b, window=2) == pytest.approx(dtw_distance(b, a, window=2))
        assert dtw_distance(a, b) > 0.0


def test_mismatched_dimensions_are_a_data_error():
    with pytest.raises(DataError, match="a has 2 dimensions but b has 3"):
        dtw_distance(np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(ConfigError, match="'window' parameter"):
        dtw_distance([1.0], [1.0], window=-1)


# -- the estimator -----------------------------------------------------------------------
def test_every_layer_uses_the_one_prefix_rule():
    from cttm.data.events import prefix_length as data_prefix_length
    from cttm.evaluation.partial import prefix_length as evaluation_prefix_length

    assert data_prefix_length is prefix_length
    assert evaluation_prefix_length is prefix_length


def test_separable_bumps_are_classified_at_full_and_early_tau():
    X, y = _bump_events(seed=0, n=40)
    Xt, yt = _bump_events(seed=1, n=40)
    clf = DTWClassifier(n_templates=10, n_features=3, random_state=0).fit(X, y)
    assert (clf.predict(Xt) == yt).mean() >= 0.9
    half = [x[: prefix_length(len(x), 0.5)] for x in Xt]
    assert (clf.predict(half, tau=0.5) == yt).mean() >= 0.85
    proba = clf.predict_proba(Xt)
    assert proba.shape == (len(Xt), 2)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    np.testing.assert_array_equal(proba.argmax(axis=1), clf.predict(Xt))


def test_prediction_is_brute_force_one_nearest_template():
    X, y = _bump_events(seed=4, n=20)
    Xt, _ = _bump_events(seed=5, n=10)
    clf = DTWClassifier(n_templates=6, n_features=3, random_state=1).fit(X, y)
    tau = 0.4
    queries = clf.feature_extractor_.transform([x[: prefix_length(len(x), tau)] for x in Xt])
    templates = clf.feature_extractor_.transform(
        [t[: prefix_length(len(t), tau)] for t in clf.templates_])
    expected_d = np.empty((len(Xt), 2))
    for qi, q in enumerate(queries):
        d = np.array([dtw_distance(q, t) for t in templates])
        for c in (0, 1):
            expected_d[qi, c] = d[clf.template_labels_ == c].min()
    got = clf.class_distances([x[: prefix_length(len(x), tau)] for x in Xt], tau=tau)
    np.testing.assert_allclose(got, expected_d, rtol=1e-12)
    p_give = clf.predict_proba([x[: prefix_length(len(x), tau)] for x in Xt], tau=tau)[:, 1]
    np.testing.assert_allclose(p_give, expected_d[:, 0] / expected_d.sum(axis=1))


def test_tau_cuts_the_templates_to_their_own_prefix():
    X, y = _bump_events(seed=6, n=12)
    clf = DTWClassifier(n_templates=3, n_features=2, random_state=0).fit(X, y)
    # A template's own prefix at τ is at distance 0 from itself only when the templates are
    # cut at the same τ; full-length templates are not.
    j = 0
    own = clf.templates_[j][: prefix_length(len(clf.templates_[j]), 0.3)]
    assert clf.class_distances([own], tau=0.3)[0, clf.template_labels_[j]] == 0.0
    assert clf.class_distances([own])[0, clf.template_labels_[j]] > 0.0


def test_k_neighbors_uses_the_mean_of_the_k_nearest_per_class():
    X, y = _bump_events(seed=7, n=20)
    clf = DTWClassifier(n_templates=5, n_neighbors=3, n_features=2, random_state=0).fit(X, y)
    q = clf.feature_extractor_.transform(X[:3])
    templates = clf.feature_extractor_.transform(clf.templates_)
    got = clf.class_distances(X[:3])
    for qi in range(3):
        d = np.array([dtw_distance(q[qi], t) for t in templates])
        for c in (0, 1):
            assert got[qi, c] == pytest.approx(np.sort(d[clf.template_labels_ == c])[:3].mean())


def test_window_and_normalize_reach_the_kernel():
    X, y = _bump_events(seed=8, n=12)
    free = DTWClassifier(n_templates=3, n_features=2, random_state=0).fit(X, y)
    tight = clone(free).set_params(window=0).fit(X, y)
    normed = clone(free).set_params(normalize="n+m").fit(X, y)
    d_free, d_tight, d_norm = (e.class_distances(X) for e in (free, tight, normed))
    assert np.all(d_tight >= d_free) and np.any(d_tight > d_free)
    assert np.all(d_norm < d_free[d_free > 0].max())


def test_templates_are_seeded_per_class():
    X, y = _bump_events(seed=9, n=30)
    a = DTWClassifier(n_templates=4, n_features=2, random_state=3).fit(X, y)
    b = DTWClassifier(n_templates=4, n_features=2, random_state=3).fit(X, y)
    c = DTWClassifier(n_templates=4, n_features=2, random_state=4).fit(X, y)
    np.testing.assert_array_equal(a.template_indices_, b.template_indices_)
    assert not np.array_equal(a.template_indices_, c.template_indices_)
    assert np.bincount(a.template_labels_).tolist() == [4, 4]
    assert np.all(y[a.template_indices_] == a.template_labels_)
    np.testing.assert_array_equal(a.predict(X), b.predict(X))
    # Fewer events than templates: all of them.
    few = DTWClassifier(n_templates=100, n_features=2).fit(X, y)
    assert len(few.templates_) == len(X)


def test_clone_and_get_params_round_trip():
    clf = DTWClassifier(n_templates=7, n_neighbors=2, window=0.2, normalize="path",
                        n_features=4, features=FeatureConfig(filters=("identity", "sobel")),
                        random_state=5)
    twin = clone(clf)
    assert twin.get_params() == clf.get_params()
    assert DTWClassifier(**clf.get_params()).get_params() == clf.get_params()


def test_unfitted_predict_names_the_estimator():
    with pytest.raises(NotFittedError, match="This DTWClassifier instance is not fitted yet"):
        DTWClassifier().predict([np.zeros((3, 2))])


def test_wrong_channel_count_names_the_event_and_both_counts():
    X, y = _bump_events(n=12, m=4)
    clf = DTWClassifier(n_templates=3, n_features=2).fit(X, y)
    with pytest.raises(DataError, match=r"Event 1 has 3 channels but the model was fitted on 4"):
        clf.predict([X[0], X[1][:, :3]])


def test_bad_parameters_are_config_errors():
    X, y = _bump_events(n=12)
    with pytest.raises(ConfigError,
                       match="'n_templates' parameter must be an int in the range \\[1, "):
        DTWClassifier(n_templates=0).fit(X, y)
    with pytest.raises(ConfigError, match="'n_neighbors' parameter \\(5\\) exceeds"):
        DTWClassifier(n_templates=3, n_neighbors=5).fit(X, y)
    with pytest.raises(ConfigError, match="'window' parameter"):
        DTWClassifier(window=1.5).fit(X, y)
    with pytest.raises(ConfigError, match="'tau' parameter must be in the range"):
        DTWClassifier(n_templates=2, n_features=2).fit(X, y).predict(X, tau=0.0)


def test_fitted_state_comes_from_training_events_only():
    X, y = _bump_events(seed=10, n=16)
    other, _ = _bump_events(seed=11, n=16, bump=8.0)
    clf = DTWClassifier(n_templates=4, n_features=2, random_state=0).fit(X, y)
    before = copy.deepcopy(clf.__dict__)
    clf.predict(other, tau=0.5)
    clf.predict_proba(other)
    fe_before, fe_after = before["feature_extractor_"], clf.feature_extractor_
    np.testing.assert_array_equal(fe_before.mean_, fe_after.mean_)
    np.testing.assert_array_equal(fe_before.scale_, fe_after.scale_)
    assert fe_before.selected_names_ == fe_after.selected_names_
    np.testing.assert_array_equal(before["template_indices_"], clf.template_indices_)
    for t0, t1 in zip(before["templates_"], clf.templates_, strict=True):
        np.testing.assert_array_equal(t0, t1)
    # The statistics are the training events' own: a FeatureExtractor fitted on X alone.
    ref = FeatureExtractor(features=FeatureConfig(n_selected=2)).fit(X, y)
    np.testing.assert_array_equal(fe_after.mean_, ref.mean_)
    assert fe_after.selected_names_ == ref.selected_names_
    assert not np.allclose(fe_after.mean_, FeatureExtractor(
        features=FeatureConfig(n_selected=2)).fit(X + other, np.r_[y, y]).mean_)
