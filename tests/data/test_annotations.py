"""TextGrid and events.tsv readers, label mapping, and Cohen's κ on the 20 Hz grid."""

import numpy as np
import pytest
from sklearn.metrics import cohen_kappa_score

from cttm.data.annotations import (
    agreement,
    annotations_from_values,
    label_grid,
    read_annotation_tsv,
    read_annotations,
    read_textgrid,
)
from cttm.data.segment import Annotations
from cttm.exceptions import ConfigError, DataError, DatasetFormatError


def ann(*rows):
    return Annotations(np.array([r[0] for r in rows], dtype=float),
                       np.array([r[1] for r in rows], dtype=float),
                       np.array([r[2] for r in rows]))


@pytest.fixture
def textgrid(tmp_path):
    Praat = pytest.importorskip("pympi.Praat", reason="pympi-ling (extra [elan]) not installed")
    grid = Praat.TextGrid(xmax=10.0)
    turns = grid.add_tier("turns")
    turns.add_interval(1.0, 2.25, "give")
    turns.add_interval(2.25, 3.0, "")
    turns.add_interval(3.0, 3.5, "keep")
    turns.add_interval(4.0, 4.5, "   ")
    grid.add_tier("points", tier_type="TextTier").add_point(1.0, "x")
    path = tmp_path / "a.TextGrid"
    grid.to_file(str(path))
    return path


def test_textgrid_interval_tier_with_empty_intervals_dropped(textgrid):
    a = read_textgrid(textgrid, "turns")
    assert a.onset_s.tolist() == [1.0, 3.0]
    assert a.duration_s.tolist() == [1.25, 0.5]
    assert a.label.tolist() == ["give", "keep"]
    assert read_annotations(textgrid, tier="turns", offset_s=2.0).onset_s.tolist() == [3.0, 5.0]


def test_textgrid_tier_errors(textgrid):
    with pytest.raises(DataError, match=r"no tier named 'x'. Tiers: \['points', 'turns'\]"):
        read_textgrid(textgrid, "x")
    with pytest.raises(DataError, match="tier 'points' is a TextTier"):
        read_textgrid(textgrid, "points")
    with pytest.raises(ConfigError, match="name the annotation tier"):
        read_annotations(textgrid)


def test_tsv_default_reuses_events_tsv_and_maps_other_labels(tmp_path):
    plain = tmp_path / "events.tsv"
    plain.write_text("onset\tduration\ttrial_type\tnote\n1.5\t0.5\tgive\ta\n3\t1\tkeep\tb\n")
    a = read_annotation_tsv(plain)
    assert a.label.tolist() == ["give", "keep"] and a.extra["note"].tolist() == ["a", "b"]
    assert read_annotation_tsv(plain, offset_s=1.0).onset_s.tolist() == [2.5, 4.0]
    coded = tmp_path / "coded.tsv"
    coded.write_text("onset\tduration\tcode\n1.5\t0.5\tREQ\n3\t1\tOP\n4.5\t1\tn/a\n")
    with pytest.raises(DataError, match=r"unknown annotation value 'n/a' at 4.500 s"):
        read_annotation_tsv(coded, label_column="code", label_map={"REQ": "give", "OP": "keep"})
    b = read_annotation_tsv(coded, label_column="code", label_map={"REQ": "give", "OP": "keep"},
                            ignore_unknown=True)
    assert b.label.tolist() == ["give", "keep"] and b.duration_s.tolist() == [0.5, 1.0]
    with pytest.raises(DatasetFormatError, match="missing column"):
        read_annotation_tsv(coded, label_column="kind", label_map={})


def test_label_map_values_must_be_give_or_keep():
    with pytest.raises(ConfigError, match="must be 'give' or 'keep'"):
        annotations_from_values([0.0], [1.0], ["a"], label_map={"a": "yes"})


def test_unknown_suffix():
    with pytest.raises(DataError, match="unknown annotation format '.csv'"):
        read_annotations("x.csv")


def test_label_grid_uses_the_segmentation_rule_and_refuses_overlaps():
    grid = label_grid(ann((0.05, 0.1, "give"), (0.2, 0.05, "keep")), 0.3)
    assert grid.tolist() == ["none", "give", "give", "none", "keep", "none"]
    with pytest.raises(DataError, match="overlaps the give event at 0.000 s"):
        label_grid(ann((0.0, 1.0, "give"), (0.5, 1.0, "keep")), 2.0)


def test_kappa_is_one_for_identical_tiers_and_matches_sklearn_on_the_grid():
    a = ann((1.0, 1.0, "give"), (3.0, 2.0, "keep"))
    b = ann((1.1, 0.9, "give"), (3.0, 1.5, "keep"), (6.0, 1.0, "give"))
    assert agreement(a, a, 10.0) == 1.0
    expected = cohen_kappa_score(label_grid(a, 10.0), label_grid(b, 10.0))
    assert agreement(a, b, 10.0) == pytest.approx(expected)
    # by hand: 200 samples; disagreements at 2 (1.0–1.1 s) + 10 (4.5–5 s) + 20 (6–7 s)
    grid_a, grid_b = label_grid(a, 10.0), label_grid(b, 10.0)
    assert int((grid_a != grid_b).sum()) == 32
    assert 0 < agreement(a, b, 10.0) < 1
