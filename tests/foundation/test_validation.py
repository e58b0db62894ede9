"""The one validation path: what each bad input is told, in scikit-learn's key phrases too."""

import numpy as np
import pytest

from cttm._validation import check_events
from cttm.exceptions import DataError

GOOD = np.zeros((3, 2))


@pytest.mark.parametrize(("events", "words"), [
    ([np.zeros(3)], r"Event 0 must be a 2-D array of shape \(L_k, M\)\. Got shape \(3,\)"),
    ([GOOD, np.zeros((0, 2))], r"Event 1 is empty \(0 samples\)"),
    ([np.zeros((4, 0))], r"Event 0 has 0 feature\(s\) \(shape=\(4, 0\)\) while a minimum of "
                         r"1 is required"),
    ([GOOD + 1j], r"Event 0 holds complex values\. Complex data not supported"),
    ([np.array([["a", "b"]])], r"Event 0 holds non-numeric values"),
    ([GOOD, np.array([[0.0, np.nan]])], r"Event 1 contains NaN at sample 0, channel 1"),
    ([np.array([[0.0], [np.inf]])], r"Event 0 contains inf at sample 1, channel 0"),
    ([np.array([[-np.inf]])], r"Event 0 contains -inf at sample 0, channel 0"),
    ([GOOD, np.zeros((2, 3))], r"Event 1 has 3 channels but event 0 has 2\.$"),
    ([], r"X holds no events"),
])
def test_bad_events_get_a_message_naming_the_event(events, words):
    with pytest.raises(DataError, match=words):
        check_events(events)


def test_a_channel_count_other_than_fitted_uses_both_wordings():
    with pytest.raises(DataError) as info:
        check_events([GOOD, np.zeros((2, 5))], n_channels=2, estimator_name="DTWClassifier",
                     fitted_hint="Did you apply the same FeatureExtractor?")
    assert str(info.value) == (
        "Event 1 has 5 channels but the model was fitted on 2 (X has 5 features, but "
        "DTWClassifier is expecting 2 features as input). Did you apply the same "
        "FeatureExtractor?")


def test_nan_is_allowed_when_asked():
    out = check_events([np.array([[np.nan, 1.0]])], allow_nan=True)
    assert np.isnan(out[0][0, 0]) and out[0].dtype == np.float64
