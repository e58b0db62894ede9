"""Percentile quantiser (§IV-B): fences, the level formula, clipping, constant features."""

import numpy as np
import pytest

from cttm.config import QuantizeConfig
from cttm.encoding import PercentileQuantizer, quantize_levels
from cttm.exceptions import ConfigError, DataError, NotFittedError


def test_fences_are_training_percentiles_per_feature():
    rng = np.random.default_rng(0)
    X = [rng.normal(size=(30, 2)) * [1.0, 5.0] for _ in range(4)]
    qz = PercentileQuantizer().fit(X)
    frames = np.concatenate(X)
    np.testing.assert_array_equal(qz.low_, np.percentile(frames, 1, axis=0))
    np.testing.assert_array_equal(qz.high_, np.percentile(frames, 99, axis=0))
    assert qz.n_features_in_ == 2


def test_level_formula_and_clipping():
    # r1 = 0, r99 = 2, V = 40: q = int(s / 2 * 40) = int(20 s)
    low, high = np.array([0.0]), np.array([2.0])
    s = np.array([[-5.0], [-0.01], [0.0], [0.049], [0.05], [1.0], [1.999], [2.0], [7.0]])
    assert quantize_levels(s, low, high, 40).ravel().tolist() == [0, 0, 0, 0, 1, 20, 39, 39, 39]


def test_levels_lie_in_range_on_test_data():
    rng = np.random.default_rng(1)
    qz = PercentileQuantizer().fit([rng.normal(size=(200, 3))])
    out = qz.transform([rng.normal(scale=10, size=(500, 3))])[0]
    assert out.dtype == np.int64
    assert out.min() == 0 and out.max() == 39
    assert set(np.unique(out)) <= set(range(40))


def test_training_frames_fill_the_levels():
    X = [np.linspace(0.0, 1.0, 1001)[:, None]]
    out = PercentileQuantizer().fit(X).transform(X)[0].ravel()
    assert set(out.tolist()) == set(range(40))


def test_constant_feature_is_an_error_naming_it():
    X = [np.column_stack([np.arange(10.0), np.full(10, 3.0)])]
    qz = PercentileQuantizer(feature_names=["Epoc.gyro_y_identity", "Kinect.lean_x_sobel"])
    with pytest.raises(DataError, match=r"Feature 'Kinect.lean_x_sobel' \(column 1\) is constant "
                                        r"between its fences .*r1 = r99 = 3.*"
                                        r"constant_feature='middle' to map it to level 20"):
        qz.fit(X)


def test_constant_feature_can_map_to_the_middle_level():
    X = [np.column_stack([np.arange(10.0), np.full(10, 3.0)])]
    qz = PercentileQuantizer(constant_feature="middle").fit(X)
    assert qz.constant_.tolist() == [False, True]
    out = qz.transform([np.array([[0.0, -100.0], [9.0, 100.0]])])[0]
    assert out[:, 1].tolist() == [20, 20]


def test_from_config_and_parameter_errors():
    qz = PercentileQuantizer.from_config(QuantizeConfig(n_levels=8, constant_feature="middle"))
    assert qz.get_params()["n_levels"] == 8 and qz.constant_feature == "middle"
    X = [np.arange(10.0)[:, None]]
    with pytest.raises(ConfigError, match="low_percentile < high_percentile"):
        PercentileQuantizer(low_percentile=99, high_percentile=1).fit(X)
    with pytest.raises(ConfigError, match="'n_levels' parameter must be an int >= 2"):
        PercentileQuantizer(n_levels=1).fit(X)
    with pytest.raises(ConfigError, match="'constant_feature' parameter must be one of"):
        PercentileQuantizer(constant_feature="drop").fit(X)


def test_bad_input():
    with pytest.raises(NotFittedError, match="PercentileQuantizer instance is not fitted"):
        PercentileQuantizer().transform([np.zeros((2, 1))])
    qz = PercentileQuantizer().fit([np.arange(20.0).reshape(10, 2)])
    with pytest.raises(DataError, match=r"Event 0 has 3 channels but the model was fitted on 2 "
                                        r"\(X has 3 "
                                        r"features, but PercentileQuantizer is expecting 2 "
                                        r"features as input\)\. Did you apply the same "
                                        r"PercentileQuantizer\?"):
        qz.transform([np.zeros((2, 3))])
    with pytest.raises(DataError, match=r"Event 0 contains inf at sample 0, channel 1"):
        qz.transform([np.array([[0.0, np.inf]])])
    with pytest.raises(DataError, match="is empty"):
        qz.transform([np.zeros((0, 2))])


def test_transform_of_ragged_events_equals_each_event_alone():
    rng = np.random.default_rng(3)
    events = [rng.normal(size=(n, 3)) for n in (1, 7, 2, 30, 1)]
    events[2][:, 1] = 1e300  # far beyond the fences: clipped, as alone
    q = PercentileQuantizer(n_levels=40).fit(events)
    out = q.transform(events)
    assert [x.shape for x in out] == [x.shape for x in events]
    for x, levels in zip(events, out, strict=True):
        np.testing.assert_array_equal(levels, quantize_levels(x, q.low_, q.high_, 40))
