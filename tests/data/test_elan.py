"""ELAN .eaf tiers: tier selection, ms → s, label mapping, clock offset or sync marker,
exact round trips through the dataset layout."""

import numpy as np
import pytest

pympi = pytest.importorskip("pympi", reason="pympi-ling (extra [elan]) is not installed")

from cttm.data.elan import list_tiers, read_eaf, sync_offset_s  # noqa: E402
from cttm.data.segment import Recording  # noqa: E402
from cttm.data.tables import load_dataset, save_dataset  # noqa: E402
from cttm.exceptions import ConfigError, DataError, DatasetFormatError  # noqa: E402


def make_eaf(path, tiers):
    eaf = pympi.Elan.Eaf()
    for name, annotations in tiers.items():
        eaf.add_tier(name)
        for start_ms, end_ms, value in annotations:
            eaf.add_annotation(name, start_ms, end_ms, value)
    pympi.Elan.to_eaf(str(path), eaf)
    return path


@pytest.fixture
def eaf_file(tmp_path):
    return make_eaf(tmp_path / "s.eaf", {
        "turns": [(1000, 2350, "give"), (2350, 4000, "keep"), (5005, 5500, "give")],
        "coder2": [(1050, 2300, "request"), (2400, 4000, "operate"), (6000, 6100, "chat")],
        "sync": [(500, 600, "clap")],
    })


def test_tier_read_in_seconds_with_labels_and_raw_values(eaf_file):
    assert set(list_tiers(eaf_file)) >= {"turns", "coder2", "sync"}
    ann = read_eaf(eaf_file, "turns")
    assert ann.onset_s.tolist() == [1.0, 2.35, 5.005]
    np.testing.assert_allclose(ann.duration_s, [1.35, 1.65, 0.495])
    assert ann.label.tolist() == ["give", "keep", "give"]
    assert ann.extra["value"].tolist() == ["give", "keep", "give"]


def test_label_map_and_unknown_values(eaf_file):
    mapping = {"request": "give", "operate": "keep"}
    with pytest.raises(DataError, match=r"unknown annotation value 'chat' at 6.000 s"):
        read_eaf(eaf_file, "coder2", label_map=mapping)
    ann = read_eaf(eaf_file, "coder2", label_map=mapping, ignore_unknown=True)
    assert ann.label.tolist() == ["give", "keep"]
    assert ann.extra["value"].tolist() == ["request", "operate"]


def test_explicit_offset_moves_video_time_to_recording_time(eaf_file):
    ann = read_eaf(eaf_file, "turns", offset_s=-0.5)
    np.testing.assert_allclose(ann.onset_s, [0.5, 1.85, 4.505])
    with pytest.raises(DataError, match="before the recording starts. Is the clock offset"):
        read_eaf(eaf_file, "turns", offset_s=-2.0)


def test_sync_marker_gives_the_offset(eaf_file):
    # the clap is at 0.5 s of video and 10.25 s of recording
    assert sync_offset_s(eaf_file, "sync", 10.25) == pytest.approx(9.75)
    ann = read_eaf(eaf_file, "turns", sync_tier="sync", sync_time_s=10.25)
    np.testing.assert_allclose(ann.onset_s, [10.75, 12.1, 14.755])
    with pytest.raises(ConfigError, match="both sync_tier"):
        read_eaf(eaf_file, "turns", sync_tier="sync")
    with pytest.raises(DataError, match="holds no annotation with value 'bang'"):
        read_eaf(eaf_file, "turns", sync_tier="sync", sync_time_s=1.0, sync_value="bang")


def test_unknown_tier_lists_the_tiers(eaf_file):
    with pytest.raises(DataError, match=r"no tier named 'Turns'. Tiers: \[.*'turns'"):
        read_eaf(eaf_file, "Turns")


def test_missing_and_corrupt_files(tmp_path):
    with pytest.raises(DatasetFormatError, match="file not found"):
        read_eaf(tmp_path / "none.eaf", "t")
    bad = tmp_path / "bad.eaf"
    bad.write_text("<ANNOTATION_DOCUMENT")
    with pytest.raises(DatasetFormatError, match="not a readable ELAN file"):
        read_eaf(bad, "t")


def test_round_trip_through_the_dataset_layout_is_exact(eaf_file, tmp_path):
    ann = read_eaf(eaf_file, "turns")
    rec = Recording(np.zeros((200, 1)), ("c",), 20.0, "S1", 1)
    save_dataset(tmp_path / "ds", [rec], [ann])
    back = load_dataset(tmp_path / "ds").annotations[0]
    np.testing.assert_array_equal(back.onset_s, ann.onset_s)
    np.testing.assert_array_equal(back.duration_s, ann.duration_s)
    np.testing.assert_array_equal(back.label, ann.label)
    assert back.extra["value"].tolist() == ann.extra["value"].tolist()


def test_elan_write_read_round_trip_keeps_milliseconds(tmp_path):
    times = [(0, 1, "give"), (1, 2, "keep"), (123456, 123457, "give")]
    ann = read_eaf(make_eaf(tmp_path / "r.eaf", {"t": times}), "t")
    assert [round(o * 1000) for o in ann.onset_s] == [0, 1, 123456]
    ends = ann.onset_s + ann.duration_s
    assert [round(e * 1000) for e in ends] == [1, 2, 123457]
