"""The dataset folder layout: exact round trips and clear errors for bad files."""

import numpy as np
import pandas as pd
import pytest

from cttm.data.synthetic import SimulatorConfig, simulate
from cttm.data.tables import load_dataset, save_dataset
from cttm.exceptions import DatasetFormatError


@pytest.fixture(scope="module")
def small():
    return simulate(SimulatorConfig(n_subjects=2, n_trials=2), seed=3)


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_save_load_round_trip_is_exact(tmp_path, small, fmt):
    save_dataset(tmp_path, small.recordings, small.annotations, name="x", units=small.units,
                 signal_format=fmt)
    loaded = load_dataset(tmp_path)
    assert loaded.name == "x" and loaded.units == small.units
    for a, b in zip(small.recordings, loaded.recordings, strict=True):
        np.testing.assert_array_equal(a.signals, b.signals)
        assert (a.subject, a.trial, a.channel_names) == (b.subject, b.trial, b.channel_names)
    ea, eb = small.events, loaded.events
    assert len(ea) == len(eb)
    assert all(np.array_equal(x, y) for x, y in zip(ea.X, eb.X, strict=True))
    np.testing.assert_array_equal(ea.y, eb.y)
    np.testing.assert_array_equal(ea.onsets_s, eb.onsets_s)
    pd.testing.assert_frame_equal(ea.metadata, eb.metadata)


def write(tmp_path, small):
    save_dataset(tmp_path, small.recordings, small.annotations, signal_format="csv")
    return tmp_path / "sub-P01" / "trial-1"


def test_missing_column_names_the_file(tmp_path, small):
    folder = write(tmp_path, small)
    frame = pd.read_csv(folder / "signals.csv").drop(columns=["Myo.emg3"])
    frame.to_csv(folder / "signals.csv", index=False)
    with pytest.raises(DatasetFormatError, match=r"signals.csv: .*missing \['Myo.emg3'\]"):
        load_dataset(tmp_path)


def test_unparsable_number_names_file_row_and_column(tmp_path, small):
    folder = write(tmp_path, small)
    lines = (folder / "signals.csv").read_text().splitlines()
    cells = lines[5].split(",")
    cells[3] = "abc"
    lines[5] = ",".join(cells)
    (folder / "signals.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(DatasetFormatError, match=r"signals.csv: row 6, column 'Myo.emg2': "
                                                 r"cannot parse 'abc'"):
        load_dataset(tmp_path)


def test_missing_trial_file(tmp_path, small):
    folder = write(tmp_path, small)
    (folder / "signals.csv").unlink()
    with pytest.raises(DatasetFormatError, match=r"trial-1: no signals.parquet or signals.csv"):
        load_dataset(tmp_path)
    folder2 = tmp_path / "sub-P01" / "trial-2"
    (folder2 / "events.tsv").unlink()
    (folder / "signals.csv").write_text("time\n")  # keep trial 1 broken differently
    with pytest.raises(DatasetFormatError):
        load_dataset(tmp_path)


def test_event_outside_the_recording_names_row(tmp_path, small):
    folder = write(tmp_path, small)
    events = pd.read_csv(folder / "events.tsv", sep="\t")
    events.loc[2, "onset"] = 10_000.0
    events.to_csv(folder / "events.tsv", sep="\t", index=False)
    with pytest.raises(DatasetFormatError, match=r"events.tsv: row 4: event 10000.000"):
        load_dataset(tmp_path)


def test_unknown_trial_type_names_row(tmp_path, small):
    folder = write(tmp_path, small)
    events = pd.read_csv(folder / "events.tsv", sep="\t")
    events.loc[0, "trial_type"] = "handover"
    events.to_csv(folder / "events.tsv", sep="\t", index=False)
    with pytest.raises(DatasetFormatError, match=r"row 2: unknown trial_type 'handover'"):
        load_dataset(tmp_path)


def test_non_monotonic_times_and_wrong_rate(tmp_path, small):
    folder = write(tmp_path, small)
    frame = pd.read_csv(folder / "signals.csv")
    frame.loc[10, "time"] = frame.loc[8, "time"]
    frame.to_csv(folder / "signals.csv", index=False)
    with pytest.raises(DatasetFormatError, match=r"row 12: .*does not increase"):
        load_dataset(tmp_path)
    frame = pd.read_csv(folder / "signals.csv")
    frame["time"] = np.arange(len(frame)) / 25.0
    frame.to_csv(folder / "signals.csv", index=False)
    with pytest.raises(DatasetFormatError, match=r"off the 20 Hz grid \(median rate in the file "
                                                 r"25 Hz\)"):
        load_dataset(tmp_path)


def test_negative_time_and_bad_toml(tmp_path, small):
    folder = write(tmp_path, small)
    frame = pd.read_csv(folder / "signals.csv")
    frame["time"] = frame["time"] - 5.0
    frame.to_csv(folder / "signals.csv", index=False)
    with pytest.raises(DatasetFormatError, match="negative time"):
        load_dataset(tmp_path)
    (tmp_path / "dataset.toml").write_text("name = [unclosed")
    with pytest.raises(DatasetFormatError, match="dataset.toml: invalid TOML"):
        load_dataset(tmp_path)
    with pytest.raises(DatasetFormatError, match="no dataset.toml"):
        load_dataset(tmp_path / "nowhere")


def test_nan_in_file_is_reported_not_dropped(tmp_path, small):
    folder = write(tmp_path, small)
    frame = pd.read_csv(folder / "signals.csv")
    frame.loc[30, "Kinect.lean_x"] = np.nan
    frame.to_csv(folder / "signals.csv", index=False, na_rep="nan")
    ds = load_dataset(tmp_path)
    with pytest.raises(Exception, match=r"channel 'Kinect.lean_x' has a non-finite value"):
        ds.segment()
    ds2 = load_dataset(tmp_path, nan_policy="interpolate")
    _, report = ds2.segment()
    assert report.n_interpolated == 1
