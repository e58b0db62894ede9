"""Bad dataset folders: each kind is refused by `load_dataset` and by `cttm info` alike.

One row per kind of damage to dataset.toml, signals.csv/.parquet or events.tsv. Every row
runs twice: through the library (a CTTMError subclass naming the file and row, key or
channel) and through the CLI (exit 1, one line, no traceback); the files never change.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _kit import (
    Case,
    assert_cli_error,
    assert_names,
    events_of,
    hashes,
    replace_text,
    run_cli,
    set_cell,
    set_line,
    signals_of,
    write_tiny_dataset,
)

from cttm.data.tables import load_dataset
from cttm.exceptions import DataError, DatasetFormatError

TOML = "dataset.toml"
RATE_LINE = "sample_rate_hz = 20.0"
CHANNEL_LINES = 'channels = ["c0", "c1", "c2"]\nunits = ["", "", ""]'
S1_PATH = 'path = "sub-S1/trial-1"'


def toml(old: str, new: str):
    return lambda d: replace_text(d / TOML, old, new)


def toml_head(extra: str):
    """dataset.toml without its [[trials]] tables, plus `extra` lines."""
    def build(d: Path) -> None:
        head = (d / TOML).read_text(encoding="utf-8").split("[[trials]]")[0]
        (d / TOML).write_text(head.replace('name = "tiny"\n', f'name = "tiny"\n{extra}\n'),
                              encoding="utf-8")
    return build


def signal_cell(line: int, column: int, value: str):
    return lambda d: set_cell(signals_of(d), line, column, value)


def event_line(line: int, text: str):
    return lambda d: set_line(events_of(d), line, text)


def write_bytes(rel: str, data: bytes):
    return lambda d: (d / rel).write_bytes(data)


def rewrite_parquet(change):
    def build(d: Path) -> None:
        path = signals_of(d)
        frame = pd.read_parquet(path)
        change(frame).to_parquet(path, index=False)
    return build


def copy_trial_as(rel: str):
    def build(d: Path) -> None:
        shutil.copytree(d / "sub-S1" / "trial-1", d / rel)
        replace_text(d / TOML, S1_PATH, f'path = "{rel}"')
        replace_text(d / TOML, 'subject = "S1"', 'subject = "S0"')
    return build


def outside_copy(d: Path) -> None:
    shutil.copytree(d / "sub-S1", d.parent / "elsewhere" / "sub-S1")
    replace_text(d / TOML, S1_PATH, 'path = "../elsewhere/sub-S1/trial-1"')


def absolute_path(d: Path) -> None:
    replace_text(d / TOML, S1_PATH, f'path = "{(d / "sub-S1" / "trial-1").as_posix()}"')


SIG = "sub-S0/trial-1/signals.csv"
EVT = "sub-S0/trial-1/events.tsv"
PQ = {"format": "parquet"}

CASES = [
    # -- dataset.toml -------------------------------------------------------------------
    Case("toml-missing", lambda d: (d / TOML).unlink(), ["no dataset.toml found"],
         DatasetFormatError),
    Case("toml-syntax", toml(RATE_LINE, "sample_rate_hz = = 20"), [TOML, "invalid TOML"],
         DatasetFormatError),
    Case("toml-not-utf8", lambda d: (d / TOML).write_bytes(
        b'name = "\xff\xfe"\n' + (d / TOML).read_bytes().split(b"\n", 1)[1]),
         [TOML, "not UTF-8", "0xff"], DatasetFormatError, defect="non-UTF-8 dataset.toml"),
    Case("rate-missing", toml(RATE_LINE + "\n", ""), [TOML, "sample_rate_hz"],
         DatasetFormatError),
    Case("rate-bool", toml(RATE_LINE, "sample_rate_hz = true"),
         [TOML, "sample_rate_hz", "True"], DatasetFormatError,
         defect="sample_rate_hz = true read as 1 Hz"),
    Case("rate-string", toml(RATE_LINE, 'sample_rate_hz = "20"'), [TOML, "sample_rate_hz"],
         DatasetFormatError),
    Case("rate-zero", toml(RATE_LINE, "sample_rate_hz = 0"), [TOML, "sample_rate_hz"],
         DatasetFormatError),
    Case("rate-negative", toml(RATE_LINE, "sample_rate_hz = -20.0"),
         [TOML, "sample_rate_hz"], DatasetFormatError),
    Case("rate-nan", toml(RATE_LINE, "sample_rate_hz = nan"), [TOML, "sample_rate_hz"],
         DatasetFormatError),
    Case("rate-inf", toml(RATE_LINE, "sample_rate_hz = inf"), [TOML, "sample_rate_hz"],
         DatasetFormatError),
    Case("rate-wrong", toml(RATE_LINE, "sample_rate_hz = 10.0"),
         [SIG, "row 3", "10 Hz grid", "median rate in the file 20 Hz"], DatasetFormatError),
    Case("channels-missing", toml('channels = ["c0", "c1", "c2"]\n', ""), [TOML, "channels"],
         DatasetFormatError),
    Case("channels-empty", toml(CHANNEL_LINES, "channels = []\nunits = []"),
         [TOML, "'channels' is empty"], DatasetFormatError, defect="zero channels accepted"),
    Case("channels-numbers", toml('channels = ["c0", "c1", "c2"]', "channels = [0, 1, 2]"),
         [TOML, "channels", "0"], DatasetFormatError),
    Case("channels-duplicate", toml('channels = ["c0", "c1", "c2"]',
                                    'channels = ["c0", "c0", "c2"]'),
         [TOML, "c0", "more than once"], DatasetFormatError),
    Case("channels-string", toml('channels = ["c0", "c1", "c2"]', 'channels = "c0"'),
         [TOML, "'channels' must be a list"], DatasetFormatError),
    Case("channel-unknown", toml('channels = ["c0", "c1", "c2"]\nunits = ["", "", ""]',
                                 'channels = ["c0", "c1", "c9"]\nunits = ["", "", ""]'),
         [SIG, "missing ['c9']", "unexpected ['c2']"], DatasetFormatError),
    Case("units-length", toml('units = ["", "", ""]', 'units = [""]'), [TOML, "1 units for 3"],
         DatasetFormatError),
    Case("units-not-list", toml('units = ["", "", ""]', 'units = "mV"'), [TOML, "units"],
         DatasetFormatError),
    Case("trials-missing", toml_head(""), [TOML, "trials"], DatasetFormatError),
    Case("trials-empty", toml_head("trials = []"), [TOML, "lists no trials"],
         DatasetFormatError),
    Case("trials-strings", toml_head('trials = ["sub-S0/trial-1"]'),
         [TOML, "#1", "must be a table"], DatasetFormatError,
         defect="trials entries that are not tables"),
    Case("trials-ints", toml_head("trials = [3]"), [TOML, "#1", "must be a table"],
         DatasetFormatError, defect="trials entries that are not tables"),
    Case("trials-one-table", lambda d: (d / TOML).write_text(
        (d / TOML).read_text().split("[[trials]]")[0] + '[trials]\nsubject = "S0"\n'),
         [TOML, "'trials' must be a list"], DatasetFormatError),
    Case("trial-no-subject", toml('subject = "S1"\n', ""), [TOML, "#2", "subject"],
         DatasetFormatError),
    Case("trial-no-path", toml(S1_PATH + "\n", ""), [TOML, "#2", "path"], DatasetFormatError),
    Case("subject-bool", toml('subject = "S1"', "subject = true"), [TOML, "#2", "subject"],
         DatasetFormatError),
    Case("trial-float", toml('trial = "1"', "trial = 1.5"), [TOML, "#1", "trial"],
         DatasetFormatError),
    Case("path-duplicate", toml(S1_PATH, 'path = "sub-S0/trial-1"'),
         [TOML, "#2", "sub-S0/trial-1", "already listed by [[trials]] #1"], DatasetFormatError,
         defect="trial path listed twice (leak across LOSO groups)"),
    Case("path-duplicate-spelling", toml(S1_PATH, 'path = "sub-S0/./trial-1/"'),
         [TOML, "#2", "already listed"], DatasetFormatError,
         defect="trial path listed twice (leak across LOSO groups)"),
    Case("path-escapes", outside_copy, [TOML, "#2", "leaves the dataset folder"],
         DatasetFormatError, defect="paths that leave the dataset folder"),
    Case("path-absolute", absolute_path, [TOML, "#2", "absolute"], DatasetFormatError,
         defect="paths that leave the dataset folder"),
    Case("path-empty", toml(S1_PATH, 'path = ""'), [TOML, "#2", "'path' is empty"],
         DatasetFormatError),
    Case("trial-duplicate-id", copy_trial_as("sub-S0/trial-1b"),
         [TOML, "subject 'S0', trial 1 is already listed"], DatasetFormatError),
    Case("path-not-found", toml(S1_PATH, 'path = "sub-S9/trial-1"'),
         ["sub-S9/trial-1", "no signals.parquet or signals.csv"], DatasetFormatError),
    # -- signals.csv --------------------------------------------------------------------
    Case("signals-missing", lambda d: signals_of(d).unlink(),
         ["sub-S0/trial-1", "no signals.parquet or signals.csv", "'S0'"], DatasetFormatError),
    Case("signals-no-time", signal_cell(1, 0, "t"), [SIG, "first column must be 'time'"],
         DatasetFormatError),
    Case("signals-missing-channel", lambda d: signals_of(d).write_text(
        "\n".join(",".join(r.split(",")[:3]) for r in signals_of(d).read_text().splitlines())
        + "\n"), [SIG, "missing ['c2']"], DatasetFormatError),
    Case("signals-extra-column", lambda d: signals_of(d).write_text(
        "\n".join(r + (",x" if i == 0 else ",1") for i, r in
                  enumerate(signals_of(d).read_text().splitlines())) + "\n"),
         [SIG, "unexpected ['x']"], DatasetFormatError),
    Case("signals-text", signal_cell(12, 2, "abc"), [SIG, "row 12", "'c1'", "'abc'"],
         DatasetFormatError),
    Case("signals-empty-cell", signal_cell(7, 3, ""), [SIG, "row 7", "'c2'", "is empty"],
         DatasetFormatError),
    Case("signals-time-repeats", signal_cell(6, 0, "0.15"), [SIG, "row 6", "does not increase"],
         DatasetFormatError),
    Case("signals-time-negative", signal_cell(2, 0, "-1"), [SIG, "row 2", "negative time"],
         DatasetFormatError),
    Case("signals-time-nan", signal_cell(9, 0, "nan"), [SIG, "row 9", "not a finite"],
         DatasetFormatError),
    Case("signals-gap", signal_cell(40, 0, "1.93"), [SIG, "row 40", "off the 20 Hz grid"],
         DatasetFormatError),
    Case("signals-header-only", lambda d: signals_of(d).write_text("time,c0,c1,c2\n"),
         [SIG, "holds no samples"], DatasetFormatError),
    Case("signals-zero-bytes", lambda d: signals_of(d).write_bytes(b""),
         [SIG, "not a readable CSV"], DatasetFormatError),
    Case("signals-not-utf8", lambda d: signals_of(d).write_bytes(
        b"time,c0,c1,c2\n0,\xff\xfe,1,1\n"), [SIG], DatasetFormatError),
    Case("signals-outlier-1e300", signal_cell(11, 2, "1e300"),
         [SIG, "row 11", "'c1'", "too large"], DatasetFormatError,
         defect="finite outlier 1e300 overflows the z-score and zeroes the channel"),
    Case("signals-outlier-1.7e308", signal_cell(11, 2, "1.7e308"),
         [SIG, "row 11", "'c1'", "too large"], DatasetFormatError,
         defect="1.7e308 ends in a traceback"),
    Case("signals-nan", signal_cell(11, 2, "nan"),
         ["'c1'", "sample 9", "--nan-policy interpolate"], DataError,
         extra={"api_needles": ["'c1'", "sample 9", "nan_policy='interpolate'"]},
         defect="hints name Python parameters on the CLI"),
    Case("signals-inf", signal_cell(30, 1, "inf"), ["'c0'", "sample 28"], DataError),
    Case("signals-channel-all-nan", lambda d: signals_of(d).write_text(
        "\n".join(r if i == 0 else ",".join([*r.split(",")[:3], "nan"]) for i, r in
                  enumerate(signals_of(d).read_text().splitlines())) + "\n"),
         ["'c2'", "no finite value"], DataError,
         extra={"cli_args": ["--nan-policy", "interpolate"],
                "api_kwargs": {"nan_policy": "interpolate"}}),
    # -- signals.parquet ----------------------------------------------------------------
    Case("parquet-garbage", lambda d: signals_of(d).write_bytes(b"PAR1 not really"),
         ["signals.parquet", "not a readable Parquet"], DatasetFormatError, extra=PQ),
    Case("parquet-truncated", lambda d: signals_of(d).write_bytes(
        signals_of(d).read_bytes()[:300]), ["signals.parquet", "not a readable Parquet"],
         DatasetFormatError, extra=PQ),
    Case("parquet-string-column", rewrite_parquet(lambda f: f.assign(c1="x")),
         ["signals.parquet", "'c1'", "'x'"], DatasetFormatError, extra=PQ),
    Case("parquet-no-time", rewrite_parquet(lambda f: f.rename(columns={"time": "t"})),
         ["signals.parquet", "first column must be 'time'"], DatasetFormatError, extra=PQ),
    Case("parquet-outlier", rewrite_parquet(
        lambda f: f.assign(c2=np.where(np.arange(len(f)) == 5, 1e300, f["c2"]))),
         ["signals.parquet", "row 7", "'c2'", "too large"], DatasetFormatError, extra=PQ,
         defect="finite outlier 1e300 overflows the z-score and zeroes the channel"),
    # -- events.tsv ---------------------------------------------------------------------
    Case("events-missing", lambda d: events_of(d).unlink(), [EVT, "file not found"],
         DatasetFormatError),
    Case("events-no-trial-type", event_line(1, "onset\tduration\tkind"),
         [EVT, "missing column(s) ['trial_type']"], DatasetFormatError),
    Case("events-onset-text", event_line(5, "soon\t1\tgive"), [EVT, "row 5", "'soon'"],
         DatasetFormatError),
    Case("events-unknown-label", event_line(3, "1.4\t1\trequest"),
         [EVT, "row 3", "'request'"], DatasetFormatError),
    Case("events-negative-onset", event_line(4, "-1\t1\tgive"),
         [EVT, "row 4", "onset -1.0"], DatasetFormatError,
         defect="row numbers one line apart; np.float64(...) in messages"),
    Case("events-inf-duration", event_line(6, "6.2\tinf\tgive"), [EVT, "row 6", "duration"],
         DatasetFormatError, defect="row numbers one line apart"),
    Case("events-negative-duration", event_line(2, "0.2\t-1\tgive"),
         [EVT, "row 2", "duration -1.0"], DatasetFormatError),
    Case("events-overlap", event_line(4, "1.5\t1\tgive"),
         [EVT, "row 4", "overlaps the previous event (row 3", "subject 'S0'"], DataError,
         defect="segmentation errors do not name events.tsv and its row"),
    Case("events-zero-length", event_line(4, "2.6\t0\tgive"),
         [EVT, "row 4", "holds no samples", "subject 'S0'"], DataError,
         defect="segmentation errors do not name events.tsv and its row"),
    Case("events-outside", event_line(9, "9.5\t1\tkeep"),
         [EVT, "row 9", "outside the recording"], DatasetFormatError),
    Case("events-header-only", lambda d: events_of(d).write_text(
        "onset\tduration\ttrial_type\n"), [EVT, "holds no events"], DataError,
         defect="segmentation errors do not name events.tsv"),
    Case("events-not-utf8", lambda d: events_of(d).write_bytes(
        b"onset\tduration\ttrial_type\n0.2\t1\tg\xffve\n"), [EVT], DatasetFormatError),
    Case("events-binary", lambda d: events_of(d).write_bytes(bytes(range(256)) * 4), [EVT],
         DatasetFormatError),
]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
@pytest.mark.parametrize("via", ["api", "cli"])
def test_bad_dataset_is_refused_naming_the_fault(case: Case, via: str, tmp_path: Path):
    folder = write_tiny_dataset(tmp_path / "ds", signal_format=case.extra.get("format", "csv"))
    case.build(folder)
    before = hashes(tmp_path)
    if via == "api":
        with pytest.raises(case.error) as info:
            load_dataset(folder, **case.extra.get("api_kwargs", {})).segment()
        assert_names(str(info.value), case.extra.get("api_needles", case.needles_for(folder)))
    else:
        result = run_cli(["info", folder, *case.extra.get("cli_args", [])])
        assert_cli_error(result, case.needles_for(folder))
    assert hashes(tmp_path) == before, "an input file changed"


def test_the_tiny_dataset_itself_loads():
    """The suite's rows differ from a dataset that loads: one edit each, nothing else."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        folder = write_tiny_dataset(Path(tmp) / "ds")
        events = load_dataset(folder).events
        assert len(events) == 24 and events.channel_names == ("c0", "c1", "c2")
        assert run_cli(["info", folder]).exit_code == 0
