"""Bad recordings and manifests: truncated, byte-flipped or malformed XDF files, and
manifests that leak or cannot be read, through `read_xdf`, `import_manifest` and
`cttm import`. A file cut short is refused by default (it used to return half its data
without a word); every other damage is a CTTMError naming the file; no file changes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _kit import assert_cli_error, assert_names, hashes, run_cli
from xdf_writer import XdfWriter

from cttm.data.importer import import_manifest, read_manifest
from cttm.data.xdf import read_xdf
from cttm.exceptions import CTTMError, DatasetFormatError

pytest.importorskip("pyxdf")


def session_xdf(path: Path, *, seed: int = 0) -> Path:
    """Two numeric streams (100 Hz EMG, 50 Hz IMU) over 6 s and a give/keep marker stream."""
    rng = np.random.default_rng(seed)
    w = XdfWriter()
    emg = w.add_stream("Myo", "EMG", "float32", 100.0, labels=["e1", "e2"])
    imu = w.add_stream("Imu", "IMU", "double64", 50.0, labels=["gx"])
    mrk = w.add_stream("Turns", "Markers", "string", 0.0)
    t_emg = 100.0 + np.arange(600) / 100.0
    t_imu = 100.0 + np.arange(300) / 50.0
    for part in np.array_split(np.arange(600), 3):  # three chunks, so a cut can fall between
        w.samples(emg, t_emg[part], rng.normal(size=(part.size, 2)))
    w.samples(imu, t_imu, rng.normal(size=(300, 1)))
    w.samples(mrk, 100.0 + np.array([1.0, 2.0, 3.0, 4.5]),
              ["give_start", "give_end", "keep_start", "keep_end"])
    return w.save(path)


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> bytes:
    return session_xdf(tmp_path_factory.mktemp("xdf") / "good.xdf").read_bytes()


def test_the_intact_file_reads_without_truncation_messages(good, tmp_path):
    path = tmp_path / "s.xdf"
    path.write_bytes(good)
    rec, ann, report = read_xdf(path)
    assert rec.signals.shape == (120, 3) and len(ann) == 2 and report.truncated == ()


CUT_FRACTIONS = [k / 24 for k in range(1, 24)] + [0.999]


@pytest.mark.parametrize("fraction", CUT_FRACTIONS, ids=[f"cut-{f:.3f}" for f in CUT_FRACTIONS])
def test_truncated_file_is_refused_naming_the_file(fraction, good, tmp_path):
    path = tmp_path / "cut.xdf"
    path.write_bytes(good[: int(len(good) * fraction)])
    before = hashes(tmp_path)
    with pytest.raises(CTTMError) as info:
        read_xdf(path)
    assert_names(str(info.value), ["cut.xdf"])
    assert hashes(tmp_path) == before


def test_truncated_file_reads_on_request_and_says_so(good, tmp_path):
    """The defect: a cut file returned its first part silently. Now it is refused, or read
    with on_truncated='warn' and reported."""
    path = tmp_path / "cut.xdf"
    path.write_bytes(good[: int(len(good) * 0.9)])
    with pytest.raises(DatasetFormatError, match="truncated or corrupt.*footer"):
        read_xdf(path)
    rec, _, report = read_xdf(path, on_truncated="warn")
    assert report.truncated and "truncated" in report.messages[0]
    assert rec.signals.shape[0] > 0


FLIP_OFFSETS = list(range(0, 4)) + list(range(5, 2000, 97)) + [-30, -9, -3]


@pytest.mark.parametrize("offset", FLIP_OFFSETS, ids=[f"flip-{o}" for o in FLIP_OFFSETS])
def test_flipped_byte_is_read_or_refused_never_a_crash(offset, good, tmp_path):
    """A flipped byte may land in a sample value (the file still reads) or in structure
    (a CTTMError naming the file); anything else escaping is a defect."""
    data = bytearray(good)
    data[offset] ^= 0xFF
    path = tmp_path / "flip.xdf"
    path.write_bytes(bytes(data))
    before = hashes(tmp_path)
    try:
        rec, _, _ = read_xdf(path, streams=["EMG", "IMU"])
    except CTTMError as exc:
        assert_names(str(exc), ["flip.xdf"])
    else:
        assert rec.signals.ndim == 2 and rec.n_samples > 0
    assert hashes(tmp_path) == before


@pytest.mark.parametrize("content", [b"", b"XDF:", b"not an xdf file at all", b"\x00" * 64],
                         ids=["empty", "magic-only", "text", "zeros"])
def test_not_an_xdf_file_is_refused(content, tmp_path):
    path = tmp_path / "x.xdf"
    path.write_bytes(content)
    with pytest.raises(CTTMError) as info:
        read_xdf(path)
    assert_names(str(info.value), ["x.xdf"])


# -- manifests -----------------------------------------------------------------------------
def _manifest(tmp: Path, good: bytes, text: str, name: str = "m.toml") -> Path:
    for stem in ("a", "b"):
        (tmp / f"{stem}.xdf").write_bytes(good)
    path = tmp / name
    path.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return path


SESSION_A = '[[sessions]]\nxdf = "a.xdf"\nsubject = "S1"\n'
SESSION_B = '[[sessions]]\nxdf = "b.xdf"\nsubject = "S2"\n'

MANIFEST_ROWS = [
    ("duplicate-xdf", SESSION_A + SESSION_A.replace("S1", "S2"),
     ["m.toml", "#2", "a.xdf", "already listed"], "read"),
    ("duplicate-xdf-spelling", SESSION_A + SESSION_A.replace("S1", "S2").replace(
        '"a.xdf"', '"./a.xdf"'), ["#2", "already listed"], "read"),
    ("not-utf8", b'name = "\xff"\n' + SESSION_A.encode(), ["m.toml", "not UTF-8"], "read"),
    ("sessions-not-tables", 'sessions = ["a.xdf"]\n', ["#1", "must be a table"], "read"),
    ("no-sessions", 'name = "x"\n', ["m.toml", "no [[sessions]]"], "read"),
    ("rate-text", 'sample_rate_hz = "fast"\n' + SESSION_A, ["sample_rate_hz", "'fast'"],
     "read"),
    ("rate-bool", "sample_rate_hz = true\n" + SESSION_A, ["sample_rate_hz", "True"], "read"),
    ("rate-zero", "sample_rate_hz = 0\n" + SESSION_A, ["sample_rate_hz"], "read"),
    ("marker-duration-text", 'marker_duration_s = "long"\n' + SESSION_A,
     ["marker_duration_s"], "read"),
    ("label-map-list", 'label_map = ["give"]\n' + SESSION_A, ["label_map"], "read"),
    ("offset-text", SESSION_A + 'offset_s = "soon"\n', ["#1", "offset_s", "'soon'"], "read"),
    ("offset-inf", SESSION_A + "offset_s = inf\n", ["#1", "offset_s"], "read"),
    ("streams-number", SESSION_A + "streams = 5\n", ["#1", "streams"], "read"),
    ("no-subject", '[[sessions]]\nxdf = "a.xdf"\n', ["#1", "subject"], "read"),
    ("syntax", "[[sessions]\n", ["m.toml", "invalid TOML"], "read"),
    ("unknown-stream", SESSION_A + 'streams = ["EEG"]\n', ["a.xdf", "'EEG'"], "import"),
    ("clock-mismatch", SESSION_A + "offset_s = 1000.0\n", ["S1", "clocks do not match"],
     "import"),
    ("no-labels", SESSION_A + 'streams = ["EMG"]\n', ["#1", "no annotation file"], "import"),
]


@pytest.mark.parametrize("via", ["api", "cli"])
@pytest.mark.parametrize("row", MANIFEST_ROWS, ids=[r[0] for r in MANIFEST_ROWS])
def test_bad_manifest_is_refused(row, via, good, tmp_path):
    _, text, needles, stage = row
    path = _manifest(tmp_path, good, text)
    before = hashes(tmp_path)
    out = tmp_path / "out"
    if via == "api":
        with pytest.raises(CTTMError) as info:
            if stage == "read":
                read_manifest(path)
            else:
                import_manifest(path, out)
        assert_names(str(info.value), needles)
    else:
        assert_cli_error(run_cli(["import", path, "--out", out]), needles)
    assert hashes(tmp_path) == before
    assert not out.exists()


def test_truncated_session_is_refused_by_import_and_named(good, tmp_path):
    path = _manifest(tmp_path, good, SESSION_A + SESSION_B)
    (tmp_path / "b.xdf").write_bytes(good[:-50])  # the last stream footer is cut
    before = hashes(tmp_path)
    assert_cli_error(run_cli(["import", path, "--out", tmp_path / "out"]),
                     ["#2", "b.xdf", "truncated", "--on-truncated warn"])
    assert hashes(tmp_path) == before
    result = run_cli(["import", path, "--out", tmp_path / "out", "--on-truncated", "warn",
                      "--csv"])
    assert result.exit_code == 0, result.output
    assert "truncated" in result.output
