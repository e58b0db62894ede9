"""Segmentation of recordings by annotation tables, and its errors."""

import numpy as np
import pandas as pd
import pytest

from cttm.data.segment import Annotations, Recording, interpolate_nans, segment, segment_many
from cttm.exceptions import DataError


def recording(n=200, m=3, subject="P01", trial=1, start=0.0):
    signals = np.arange(n * m, dtype=float).reshape(n, m)
    return Recording(signals=signals, channel_names=[f"c{j}" for j in range(m)],
                     sample_rate_hz=20.0, subject=subject, trial=trial, start_time_s=start)


def ann(rows):
    return Annotations.from_frame(pd.DataFrame(rows, columns=["onset", "duration", "trial_type"]))


def test_events_hold_the_samples_of_their_windows():
    rec = recording()
    events, report = segment(rec, ann([(0.5, 1.0, "keep"), (1.5, 0.35, "give")]))
    assert events.y.tolist() == [0, 1]
    # [0.5, 1.5) s at 20 Hz = samples 10..29; [1.5, 1.85) = samples 30..36
    np.testing.assert_array_equal(events.X[0], rec.signals[10:30])
    np.testing.assert_array_equal(events.X[1], rec.signals[30:37])
    assert report.n_truncated == 0


def test_long_events_keep_their_first_39_samples_and_are_reported():
    rec = recording()
    events, report = segment(rec, ann([(1.0, 3.0, "give")]))
    np.testing.assert_array_equal(events.X[0], rec.signals[20:59])
    assert report.n_truncated == 1 and "39" in report.messages[0]
    events10, _ = segment(rec, ann([(1.0, 3.0, "give")]), max_samples=10)
    assert events10.X[0].shape[0] == 10


def test_zero_length_event_names_trial_and_time():
    with pytest.raises(DataError, match=r"row 1: give event at 2.000 s of Recording \(subject "
                                        r"'P01', trial 1\) holds no samples"):
        segment(recording(), ann([(2.0, 0.0, "give")]))


def test_overlapping_annotations_are_an_error():
    with pytest.raises(DataError, match=r"row 2: keep event at 1.500 s .* overlaps the previous "
                                        r"event \(row 1, 1.000–2.000 s\)"):
        segment(recording(), ann([(1.0, 1.0, "give"), (1.5, 1.0, "keep")]))


def test_event_outside_recording_is_an_error():
    with pytest.raises(DataError, match="lies outside the recording"):
        segment(recording(n=40), ann([(1.5, 1.0, "give")]))


def test_unknown_label_names_row():
    with pytest.raises(DataError, match=r"row 2 has unknown label 'request'"):
        ann([(0.0, 1.0, "give"), (1.0, 1.0, "request")])


def test_nan_raises_by_default_naming_channel_and_sample():
    sig = np.zeros((100, 2))
    sig[42, 1] = np.nan
    rec = Recording(signals=sig, channel_names=["a", "b"], sample_rate_hz=20.0, subject="P02",
                    trial=3)
    with pytest.raises(DataError, match=r"channel 'b' has a non-finite value \(nan\) at sample 42"):
        segment(rec, ann([(0.0, 1.0, "give")]))


def test_nan_interpolate_fills_linearly_and_reports_the_count():
    sig = np.column_stack([np.arange(100.0), np.arange(100.0) * 2])
    sig[10:13, 0] = np.nan
    rec = Recording(signals=sig, channel_names=["a", "b"], sample_rate_hz=20.0, subject="P",
                    trial=1)
    events, report = segment(rec, ann([(0.0, 1.5, "give")]), nan_policy="interpolate")
    np.testing.assert_allclose(events.X[0][:, 0], np.arange(30.0))
    assert report.n_interpolated == 3
    assert "3 non-finite values filled" in report.messages[0]
    # the original recording is untouched
    assert np.isnan(rec.signals[10, 0])
    filled, count = interpolate_nans(rec)
    assert count == 3 and np.all(np.isfinite(filled.signals))


def test_segment_many_rejects_mismatched_channels_and_rates():
    a = recording()
    b = Recording(signals=np.zeros((200, 3)), channel_names=["c0", "c1", "x"],
                  sample_rate_hz=20.0, subject="P02", trial=1)
    with pytest.raises(DataError, match=r"missing \['c2'\], extra \['x'\]"):
        segment_many([(a, ann([(0, 1, "give")])), (b, ann([(0, 1, "give")]))])
    c = Recording(signals=np.zeros((200, 3)), channel_names=["c0", "c1", "c2"],
                  sample_rate_hz=25.0, subject="P03", trial=1)
    with pytest.raises(DataError, match="25 Hz"):
        segment_many([(a, ann([(0, 1, "give")])), (c, ann([(0, 1, "give")]))])


def test_recording_rejects_bad_rate_and_shape():
    with pytest.raises(DataError, match="sample rate must be positive"):
        Recording(signals=np.zeros((5, 1)), channel_names=["a"], sample_rate_hz=0, subject="x",
                  trial=1)
    with pytest.raises(DataError, match="2 signal columns but 1 channel names"):
        Recording(signals=np.zeros((5, 2)), channel_names=["a"], sample_rate_hz=20,
                  subject="x", trial=1)
    with pytest.raises(DataError, match="negative|non-negative"):
        Annotations.from_frame(pd.DataFrame({"onset": [-1.0], "duration": [1.0],
                                             "trial_type": ["give"]}))
