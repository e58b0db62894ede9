"""EventSet: truncation, selection, summaries and validation messages."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cttm.data.events import EventSet, prefix_length
from cttm.exceptions import DataError


def make_events(lengths=(5, 3, 10), m=2):
    rng = np.random.default_rng(0)
    X = [rng.normal(size=(n, m)) for n in lengths]
    k = len(lengths)
    return EventSet(
        X=X, y=np.arange(k) % 2, subjects=np.array([f"S{i % 2}" for i in range(k)]),
        trials=np.ones(k, int), onsets_s=np.arange(k, dtype=float),
        channel_names=[f"c{j}" for j in range(m)], sample_rate_hz=20.0,
    )


@given(n=st.integers(1, 200), tau=st.floats(0.01, 1.0))
def test_prefix_length_is_max_one_ceil_tau_l(n, tau):
    expected = max(1, math.ceil(round(tau * n, 9)))
    assert prefix_length(n, tau) == expected
    assert 1 <= prefix_length(n, tau) <= n


def test_truncate_keeps_the_first_samples_of_each_event():
    ev = make_events((10, 3, 7))
    part = ev.truncate(0.3)
    assert part.lengths.tolist() == [3, 1, 3]
    for full, cut in zip(ev.X, part.X, strict=True):
        np.testing.assert_array_equal(cut, full[: cut.shape[0]])
    assert ev.truncate(1.0).lengths.tolist() == [10, 3, 7]


def test_truncate_rejects_tau_outside_unit_interval():
    with pytest.raises(Exception, match=r"\(0, 1\]"):
        make_events().truncate(1.5)


def test_select_subjects_and_unknown_subject_error():
    ev = make_events((4, 5, 6, 7))
    sel = ev.select_subjects(["S1"])
    assert sel.subjects.tolist() == ["S1", "S1"]
    assert sel.lengths.tolist() == [5, 7]
    with pytest.raises(DataError, match="Unknown subject"):
        ev.select_subjects(["nobody"])


def test_summary_counts_per_subject_and_class():
    ev = make_events((4, 5, 6, 7))
    s = ev.summary().set_index("subject")
    assert s.loc["S0", "keep"] == 2 and s.loc["S0", "give"] == 0
    assert s.loc["S1", "give"] == 2
    assert s.loc["all", "length_max"] == 7
    assert ev.counts() == {"give": 2, "keep": 2}


def test_channel_count_mismatch_names_the_event():
    with pytest.raises(DataError, match=r"Event 1 \(subject 'b', trial 1\) has 3 channels"):
        EventSet(X=[np.zeros((5, 2)), np.zeros((3, 3))], y=[1, 0], subjects=np.array(["a", "b"]),
                 trials=[1, 1], onsets_s=[0.0, 1.0], channel_names=["x", "y"], sample_rate_hz=20)


def test_nan_names_event_channel_and_sample():
    X = [np.zeros((5, 2)), np.zeros((3, 2))]
    X[1][2, 1] = np.nan
    with pytest.raises(DataError, match=r"Event 1 .* sample 2, channel 1"):
        EventSet(X=X, y=[1, 0], subjects=np.array(["a", "b"]), trials=[1, 1],
                 onsets_s=[0.0, 1.0], channel_names=["x", "y"], sample_rate_hz=20)


def test_unknown_label_and_empty_event_are_errors():
    with pytest.raises(DataError, match=r"unknown label\(s\) \[2\]"):
        EventSet(X=[np.zeros((2, 1))], y=[2], subjects=np.array(["a"]), trials=[1],
                 onsets_s=[0.0], channel_names=["x"], sample_rate_hz=20)
    with pytest.raises(DataError, match="empty"):
        EventSet(X=[np.zeros((0, 1))], y=[1], subjects=np.array(["a"]), trials=[1],
                 onsets_s=[0.0], channel_names=["x"], sample_rate_hz=20)


def test_non_numeric_data_is_an_error():
    with pytest.raises(DataError, match="non-numeric"):
        EventSet(X=[np.array([["a", "b"]])], y=[1], subjects=np.array(["a"]), trials=[1],
                 onsets_s=[0.0], channel_names=["x", "y"], sample_rate_hz=20)
