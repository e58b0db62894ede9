"""EWMA smoothing and z-score (§V-B) against hand-computed values."""

import numpy as np
import pytest

from cttm.exceptions import ConfigError, DataError
from cttm.features import ewma, fit_standardizer, standardize


def test_ewma_matches_hand_computed_sequence():
    # z0 = 1; z1 = .2*2 + .8*1 = 1.2; z2 = .2*3 + .8*1.2 = 1.56; z3 = .2*10 + .8*1.56 = 3.248
    x = np.array([[1.0, -1.0], [2.0, -2.0], [3.0, -3.0], [10.0, -10.0]])
    np.testing.assert_allclose(ewma(x, 0.2)[:, 0], [1.0, 1.2, 1.56, 3.248], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ewma(x, 0.2)[:, 1], [-1.0, -1.2, -1.56, -3.248], atol=1e-12)


def test_ewma_starts_at_first_sample_and_weight_one_is_identity():
    x = np.array([[5.0], [5.0], [5.0]])
    assert ewma(x).ravel().tolist() == [5.0, 5.0, 5.0]
    y = np.array([[3.0], [-7.0], [11.0]])
    assert ewma(y, 1.0).ravel().tolist() == [3.0, -7.0, 11.0]


def test_ewma_is_causal():
    x = np.arange(10.0)[:, None]
    x2 = x.copy()
    x2[6:] = 99.0
    np.testing.assert_array_equal(ewma(x)[:6], ewma(x2)[:6])


def test_ewma_rejects_bad_weight_and_empty_signal():
    with pytest.raises(ConfigError, match=r"'weight' parameter must be in the range \(0.0, 1.0\]"):
        ewma(np.zeros((3, 1)), 0.0)
    with pytest.raises(DataError, match="empty signal"):
        ewma(np.zeros((0, 2)))


def test_standardizer_uses_population_std_and_guards_constant_channels():
    frames = np.array([[1.0, 4.0], [3.0, 4.0]])
    mean, scale = fit_standardizer(frames)
    assert mean.tolist() == [2.0, 4.0]
    assert scale.tolist() == [1.0, 1.0]  # std of (1, 3) is 1; the constant channel gets 1
    assert standardize(np.array([[5.0, 6.0]]), mean, scale).tolist() == [[3.0, 2.0]]
