"""Hypothesis fuzzing of the readers: whatever the bytes, a dataset folder or an XDF file
either loads or raises a CTTMError; nothing else escapes and no input file changes."""

from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from _kit import events_of, hashes, signals_of, write_tiny_dataset
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cttm.data.tables import load_dataset
from cttm.exceptions import CTTMError

FUZZ = settings(max_examples=40, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])

_TEMPLATE: dict[str, Path] = {}


def template() -> Path:
    """One tiny dataset per process, copied for every example."""
    if "ds" not in _TEMPLATE:
        root = Path(tempfile.mkdtemp(prefix="cttm-fuzz-"))
        atexit.register(shutil.rmtree, root, ignore_errors=True)
        _TEMPLATE["ds"] = write_tiny_dataset(root / "ds")
    return _TEMPLATE["ds"]


def fresh_copy() -> Path:
    target = Path(tempfile.mkdtemp(prefix="cttm-fuzz-case-")) / "ds"
    shutil.copytree(template(), target)
    return target


def load_or_refuse(folder: Path) -> None:
    before = hashes(folder)
    try:
        ds = load_dataset(folder)
        events, _ = ds.segment()
        assert len(events) > 0
    except CTTMError as exc:
        assert "np.float64(" not in str(exc)
    finally:
        assert hashes(folder) == before
        shutil.rmtree(folder.parent, ignore_errors=True)


WEIRD = st.sampled_from(["", "nan", "inf", "-inf", "1e300", "-1.7e308", "1e-320", "0", "-1",
                         "give", "keep", "x", "[]", '"', "'", "\t", "1,2", "0x10", "1_0",
                         "true", "None", "\u00e9", "\x00", "9" * 400])
TOML_VALUES = st.sampled_from(["true", "0", "-1", "nan", "inf", '""', '"x"', "[]", "[1, 2]",
                               '["c0"]', "{}", "{a = 1}", "1979-05-27", '"../x"', '"/abs"',
                               '"sub-S0/trial-1"', "20.0", "1e400", '"\\u00ff"'])
TOML_KEYS = st.sampled_from(["name", "sample_rate_hz", "channels", "units", "subjects",
                             "subject", "trial", "path"])


@FUZZ
@given(line=st.integers(min_value=1, max_value=9), column=st.integers(min_value=0, max_value=2),
       value=WEIRD)
def test_fuzzed_events_tsv_cell(line, column, value):
    folder = fresh_copy()
    path = events_of(folder)
    lines = path.read_text().splitlines()
    cells = lines[line - 1].split("\t")
    cells[column] = value
    lines[line - 1] = "\t".join(cells)
    path.write_text("\n".join(lines) + "\n")
    load_or_refuse(folder)


@FUZZ
@given(line=st.integers(min_value=1, max_value=201), column=st.integers(min_value=0, max_value=3),
       value=WEIRD)
def test_fuzzed_signals_csv_cell(line, column, value):
    folder = fresh_copy()
    path = signals_of(folder)
    lines = path.read_text().splitlines()
    cells = lines[line - 1].split(",")
    cells[column] = value
    lines[line - 1] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    load_or_refuse(folder)


@FUZZ
@given(key=TOML_KEYS, value=TOML_VALUES, occurrence=st.integers(min_value=0, max_value=2))
def test_fuzzed_dataset_toml_value(key, value, occurrence):
    folder = fresh_copy()
    path = folder / "dataset.toml"
    lines = path.read_text().splitlines()
    hits = [i for i, ln in enumerate(lines) if ln.startswith(f"{key} = ")]
    if hits:
        lines[hits[occurrence % len(hits)]] = f"{key} = {value}"
    else:
        lines.insert(1, f"{key} = {value}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    load_or_refuse(folder)


@FUZZ
@given(which=st.sampled_from(["dataset.toml", "events", "signals"]),
       data=st.data())
def test_fuzzed_bytes_anywhere(which, data):
    folder = fresh_copy()
    path = {"dataset.toml": folder / "dataset.toml", "events": events_of(folder),
            "signals": signals_of(folder)}[which]
    raw = bytearray(path.read_bytes())
    n_edits = data.draw(st.integers(min_value=1, max_value=4))
    for _ in range(n_edits):
        at = data.draw(st.integers(min_value=0, max_value=len(raw) - 1))
        raw[at] = data.draw(st.integers(min_value=0, max_value=255))
    cut = data.draw(st.one_of(st.none(), st.integers(min_value=0, max_value=len(raw))))
    path.write_bytes(bytes(raw[:cut] if cut is not None else raw))
    load_or_refuse(folder)


@FUZZ
@given(data=st.data())
def test_fuzzed_xdf_bytes(data):
    pytest.importorskip("pyxdf")
    from test_xdf_files import session_xdf

    from cttm.data.xdf import read_xdf

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.xdf"
        raw = bytearray(session_xdf(path).read_bytes())
        for _ in range(data.draw(st.integers(min_value=1, max_value=3))):
            at = data.draw(st.integers(min_value=0, max_value=len(raw) - 1))
            raw[at] = data.draw(st.integers(min_value=0, max_value=255))
        cut = data.draw(st.one_of(st.none(), st.integers(min_value=0, max_value=len(raw))))
        path.write_bytes(bytes(raw[:cut] if cut is not None else raw))
        before = hashes(path)
        try:
            rec, _, _ = read_xdf(path, streams=["EMG", "IMU"],
                                 on_truncated=data.draw(st.sampled_from(["raise", "warn"])))
            assert np.asarray(rec.signals).ndim == 2
        except CTTMError:
            pass
        assert hashes(path) == before
