"""Subject bootstrap: point metrics agree with scikit-learn, intervals behave as intervals."""

import numpy as np
import pytest

from cttm.evaluation.bootstrap import (
    BootstrapPlan,
    confusion_counts,
    metric_intervals,
    metrics_from_counts,
    paired_differences,
    plan_bootstrap,
    replicate_metrics,
)
from cttm.evaluation.metrics import classification_metrics
from cttm.exceptions import ConfigError


def _data(seed=0, n_groups=8, per_group=30, accuracy=0.8):
    rng = np.random.default_rng(seed)
    groups = np.repeat([f"S{i:02d}" for i in range(n_groups)], per_group)
    y = rng.integers(0, 2, size=groups.size)
    pred = np.where(rng.random((3, groups.size)) < accuracy, y, 1 - y)
    return y, pred, groups


def test_unit_weights_reproduce_classification_metrics():
    y, pred, groups = _data()
    plan = plan_bootstrap(groups, n_boot=1000, seed=0)
    ones = BootstrapPlan(units=plan.units, weights=np.ones((1, plan.units.size)), seed=0,
                         unit="subject")
    got = replicate_metrics(ones, y, pred, groups)
    for t in range(pred.shape[0]):
        want = classification_metrics(y, pred[t])
        for key, value in got.items():
            assert value[0, t] == pytest.approx(want[key], abs=1e-12), key


def test_metrics_match_sklearn_on_degenerate_predictions():
    y = np.array([1, 1, 0, 0, 1])
    for pred in (np.zeros(5, int), np.ones(5, int), np.array([0, 0, 1, 1, 0])):
        counts = confusion_counts(y, pred[None], np.zeros(5, int), 1)[0, 0]
        got = metrics_from_counts(counts)
        want = classification_metrics(y, pred)
        for key, value in got.items():
            assert float(value) == pytest.approx(want[key]), key
    only_give = np.ones(4, int)
    counts = confusion_counts(only_give, np.array([[1, 0, 1, 1]]), np.zeros(4, int), 1)
    assert float(metrics_from_counts(counts)["balanced_accuracy"][0, 0]) == \
        pytest.approx(classification_metrics(only_give, np.array([1, 0, 1, 1]))
                      ["balanced_accuracy"])


def test_replicates_resample_whole_subjects_and_are_seeded():
    _, _, groups = _data()
    a = plan_bootstrap(groups, n_boot=1200, seed=3)
    b = plan_bootstrap(groups, n_boot=1200, seed=3)
    c = plan_bootstrap(groups, n_boot=1200, seed=4)
    assert a.weights.shape == (1200, 8)
    np.testing.assert_array_equal(a.weights, b.weights)
    assert not np.array_equal(a.weights, c.weights)
    np.testing.assert_array_equal(a.weights.sum(axis=1), 8)
    assert a.unit == "subject"


def test_interval_contains_point_and_narrows_with_more_subjects():
    y, pred, groups = _data(n_groups=6)
    plan = plan_bootstrap(groups, n_boot=2000, seed=0)
    ci = np.array(metric_intervals(plan, y, pred, groups)["macro_f1"])
    for t in range(pred.shape[0]):
        point = classification_metrics(y, pred[t])["macro_f1"]
        assert ci[t, 0] <= point <= ci[t, 1]
    y2, pred2, groups2 = _data(n_groups=60)
    plan2 = plan_bootstrap(groups2, n_boot=2000, seed=0)
    ci2 = np.array(metric_intervals(plan2, y2, pred2, groups2)["macro_f1"])
    assert np.all(ci2[:, 1] - ci2[:, 0] < ci[:, 1] - ci[:, 0])


def test_paired_difference_of_identical_methods_is_zero_and_of_better_is_positive():
    y, pred, groups = _data(accuracy=0.7)
    plan = plan_bootstrap(groups, n_boot=1000, seed=0)
    same = paired_differences(plan, y, pred, pred, groups)
    np.testing.assert_array_equal(same["f1_give"]["ci"], 0.0)
    perfect = np.tile(y, (3, 1))
    better = paired_differences(plan, y, perfect, pred, groups)["macro_f1"]
    assert all(lo > 0 for lo, _ in better["ci"])
    assert better["p_greater"] == [1.0, 1.0, 1.0]


def test_paired_interval_is_narrower_than_the_unpaired_spread():
    # Two methods that err on the same hard subject: pairing cancels the shared variation.
    rng = np.random.default_rng(1)
    groups = np.repeat(np.arange(10).astype(str), 40)
    y = rng.integers(0, 2, groups.size)
    hard = np.isin(groups, ["0", "1", "2"])
    a = np.where(hard & (rng.random(groups.size) < 0.5), 1 - y, y)
    b = np.where(rng.random(groups.size) < 0.05, 1 - a, a)
    plan = plan_bootstrap(groups, n_boot=2000, seed=0)
    diff = np.array(paired_differences(plan, y, a[None], b[None], groups)["macro_f1"]["ci"])
    ra = replicate_metrics(plan, y, a[None], groups)["macro_f1"][:, 0]
    rb = replicate_metrics(plan, y, b[None], groups)["macro_f1"][:, 0]
    independent = np.quantile(ra - rb[np.random.default_rng(0).permutation(rb.size)],
                              [0.025, 0.975])
    assert diff[0, 1] - diff[0, 0] < (independent[1] - independent[0]) / 2


def test_one_subject_falls_back_to_event_resampling():
    plan = plan_bootstrap(np.array(["only"] * 20), n_boot=1000, seed=0)
    assert plan.unit == "event" and plan.units.size == 20


def test_bad_n_boot_is_a_config_error():
    with pytest.raises(ConfigError, match="n_boot"):
        plan_bootstrap(np.array(["a", "b"]), n_boot=0)
