"""Bad model files through the library (`load_model`) and the CLI (`cttm predict`).

Rows: truncated at many offsets, a byte flipped at many offsets, header edits with and
without a recomputed digest, forged array shapes, a declared-size zip bomb, a pickle
payload, and files that are not model files at all. Each is a ModelFileError naming the
file (CLI: exit 1, one line, no traceback) or, for a flipped byte the model does not
depend on, a model that predicts exactly as before; the file on disk never changes.
Hypothesis then flips and cuts bytes at random.
"""

from __future__ import annotations

import json
import pickle
import struct
import zipfile
from pathlib import Path

import numpy as np
import pytest
from _kit import assert_cli_error, assert_names, hashes, run_cli, write_tiny_dataset
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cttm.data.tables import load_dataset
from cttm.exceptions import CTTMError, ModelFileError
from cttm.models._modelfile import digest
from cttm.models.persist import load_model, save_model


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """A tiny dataset, a prefix-lr model fitted on it (saved), and its predictions."""
    from cttm.models.prefix_lr import PrefixLogisticClassifier

    root = tmp_path_factory.mktemp("models")
    ds = write_tiny_dataset(root / "ds")
    events = load_dataset(ds).events
    model = PrefixLogisticClassifier(taus=(0.5, 1.0), channel_names=events.channel_names,
                                     random_state=0).fit(list(events.X), events.y)
    path = save_model(model, root / "good.cttm.npz")
    proba = model.predict_proba_taus(list(events.X), [1.0])
    return {"ds": ds, "good": path.read_bytes(), "X": list(events.X), "proba": proba,
            "root": root}


def _members(data: bytes, tmp: Path) -> dict[str, np.ndarray]:
    path = tmp / "src.npz"
    path.write_bytes(data)
    with np.load(path, allow_pickle=False) as archive:
        out = {k: archive[k] for k in archive.files}
    path.unlink()
    return out


def _rewrite(data: bytes, tmp: Path, *, edit_header=None, arrays=None, resign=False) -> bytes:
    """The model file with its header and/or arrays changed (digest recomputed if resign)."""
    members = _members(data, tmp)
    header = json.loads(str(members.pop("__header__")))
    if edit_header is not None:
        edit_header(header)
    members.update(arrays or {})
    if resign:
        header["arrays"] = {k: {"dtype": v.dtype.str, "shape": list(v.shape)}
                            for k, v in members.items()}
        header["sha256"] = digest(header, members)
    out = tmp / "out.npz"
    np.savez_compressed(out, __header__=np.array(json.dumps(header)), **members)
    result = out.read_bytes()
    out.unlink()
    return result


def _declared_size_bomb(data: bytes) -> bytes:
    """The same archive with every member declaring 4 GB uncompressed (a zip bomb's sign)."""
    raw = bytearray(data)
    for sig, offset in ((b"PK\x03\x04", 22), (b"PK\x01\x02", 24)):
        at = raw.find(sig)
        while at >= 0:
            raw[at + offset:at + offset + 4] = struct.pack("<I", 0xFFFFFFF0)
            at = raw.find(sig, at + 4)
    return bytes(raw)


def _pickle_member(data: bytes, tmp: Path) -> bytes:
    """An extra member holding a pickled object array (code that would run on load)."""
    src = tmp / "p.npz"
    src.write_bytes(data)
    with zipfile.ZipFile(src, "a") as zf:
        import io

        buf = io.BytesIO()
        np.save(buf, np.array([print], dtype=object), allow_pickle=True)
        zf.writestr("payload.npy", buf.getvalue())
    out = src.read_bytes()
    src.unlink()
    return out


def _array_key(data: bytes, tmp: Path, suffix: str) -> str:
    return next(k for k in _members(data, tmp) if k.endswith(suffix))


def _scale(suffix: str, factor: float):
    def build(data: bytes, tmp: Path) -> bytes:
        key = _array_key(data, tmp, suffix)
        value = _members(data, tmp)[key]
        return _rewrite(data, tmp, arrays={key: value * factor})
    return build


def _forge_shape(suffix: str, change):
    def build(data: bytes, tmp: Path) -> bytes:
        key = _array_key(data, tmp, suffix)
        value = _members(data, tmp)[key]
        return _rewrite(data, tmp, arrays={key: change(value)}, resign=True)
    return build


def _header_edit(edit, resign):
    return lambda data, tmp: _rewrite(data, tmp, edit_header=edit, resign=resign)


# (id, build(good bytes, tmp) -> bytes, needles)
ROWS = [
    ("empty-file", lambda d, t: b"", ["not a cttm model file"]),
    ("text-file", lambda d, t: b"hello\n", ["not a cttm model file"]),
    ("plain-npy", lambda d, t: _npy(np.arange(3)), ["not a cttm model file"]),
    ("raw-pickle", lambda d, t: pickle.dumps({"a": 1}), ["not a cttm model file"]),
    ("zip-without-header", lambda d, t: _zip({"a.npy": _npy(np.arange(3))}), ["no header"]),
    ("zip-other-member", lambda d, t: _zip({"notes.txt": b"hi"}), ["unexpected archive member"]),
    ("pickle-payload", _pickle_member, ["payload"]),
    ("declared-size-bomb", lambda d, t: _declared_size_bomb(d), ["zip bomb"]),
    ("array-edited", _scale("coef", 2.0), ["altered or corrupted"]),
    ("header-edited", _header_edit(lambda h: h["params"].update(C=5.0), False),
     ["SHA-256 digest"]),
    ("header-edited-resigned-bounds", _header_edit(lambda h: h["params"].update(C=-1.0), True),
     ["C"]),
    ("header-taus-resigned", _header_edit(lambda h: h["params"].update(taus=[0.5, 7.0]), True),
     ["taus"]),
    ("header-estimator-resigned", _header_edit(lambda h: h.update(estimator="os.system"), True),
     ["unknown estimator"]),
    ("header-channels-resigned", _header_edit(
        lambda h: h["fitted"].update(n_channels_in=7), True), ["channels"]),
    ("header-not-object", lambda d, t: _with_header(d, t, "[1, 2]"), ["not an object"]),
    ("header-not-json", lambda d, t: _with_header(d, t, "{nope"), ["not valid JSON"]),
    ("header-no-digest", _header_edit(lambda h: h.pop("sha256"), False), ["sha256"]),
    ("forged-coef-shape", _forge_shape("coef", lambda a: np.concatenate([a, a], axis=-1)),
     ["coef"]),
    ("forged-selected-indices", _forge_shape("selected_indices", lambda a: a + 10_000),
     ["selected_indices"]),
    ("truncated-half", lambda d, t: d[: len(d) // 2], ["not a zip archive"]),
]


def _npy(arr: np.ndarray) -> bytes:
    import io

    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    return buf.getvalue()


def _zip(members: dict[str, bytes]) -> bytes:
    import io

    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, content in members.items():
            zf.writestr(name, content)
    return buf.getvalue()


def _with_header(data: bytes, tmp: Path, text: str) -> bytes:
    members = _members(data, tmp)
    members.pop("__header__")
    out = tmp / "h.npz"
    np.savez_compressed(out, __header__=np.array(text), **members)
    result = out.read_bytes()
    out.unlink()
    return result


@pytest.mark.parametrize("via", ["api", "cli"])
@pytest.mark.parametrize("row", ROWS, ids=[r[0] for r in ROWS])
def test_bad_model_file_is_refused(row, via, setup, tmp_path):
    _, build, needles = row
    path = tmp_path / "bad.cttm.npz"
    path.write_bytes(build(setup["good"], tmp_path))
    before = hashes(path)
    if via == "api":
        with pytest.raises(ModelFileError) as info:
            load_model(path)
        assert_names(str(info.value), ["bad.cttm.npz", *needles])
    else:
        assert_cli_error(run_cli(["predict", path, setup["ds"]]), ["bad.cttm.npz", *needles])
    assert hashes(path) == before


CUTS = [1, 10, 30, 100, 300, 1000, 3000, -3000, -300, -100, -22, -10, -1]


@pytest.mark.parametrize("cut", CUTS, ids=[f"cut{c}" for c in CUTS])
def test_truncated_model_file_is_refused(cut, setup, tmp_path):
    path = tmp_path / "cut.cttm.npz"
    path.write_bytes(setup["good"][:cut])
    before = hashes(path)
    with pytest.raises(ModelFileError) as info:
        load_model(path)
    assert_names(str(info.value), ["cut.cttm.npz"])
    assert hashes(path) == before


def _loads_identically_or_refuses(path: Path, setup) -> None:
    before = hashes(path)
    try:
        model = load_model(path)
    except ModelFileError as exc:
        assert_names(str(exc), [path.name])
    else:  # a byte the zip format keeps for itself (a timestamp): nothing may change
        assert np.array_equal(model.predict_proba_taus(setup["X"], [1.0]), setup["proba"])
    assert hashes(path) == before


FLIPS = [0, 4, 8, 14, 26, 30, 40, 60, 100, 200, 400, 800, 1600, -200, -100, -60, -46, -40,
         -30, -20, -16, -12, -8, -4, -2]


@pytest.mark.parametrize("offset", FLIPS, ids=[f"flip{o}" for o in FLIPS])
def test_flipped_byte_is_refused_or_changes_nothing(offset, setup, tmp_path):
    raw = bytearray(setup["good"])
    raw[offset] ^= 0x5A
    path = tmp_path / "flip.cttm.npz"
    path.write_bytes(bytes(raw))
    _loads_identically_or_refuses(path, setup)


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzzed_model_bytes(data, setup, tmp_path):
    raw = bytearray(setup["good"])
    for _ in range(data.draw(st.integers(min_value=1, max_value=3))):
        at = data.draw(st.integers(min_value=0, max_value=len(raw) - 1))
        raw[at] = data.draw(st.integers(min_value=0, max_value=255))
    cut = data.draw(st.one_of(st.none(), st.integers(min_value=0, max_value=len(raw))))
    path = tmp_path / "fuzz.cttm.npz"
    path.write_bytes(bytes(raw[:cut] if cut is not None else raw))
    try:
        _loads_identically_or_refuses(path, setup)
    except CTTMError as exc:  # pragma: no cover - a non-ModelFileError CTTMError
        pytest.fail(f"not a ModelFileError: {type(exc).__name__}: {exc}")


def test_model_for_other_channels_is_refused_naming_them(setup, tmp_path):
    """The defect: `cttm predict` fed a model data with other channel names, silently."""
    other = write_tiny_dataset(tmp_path / "other")
    toml = other / "dataset.toml"
    toml.write_text(toml.read_text().replace('"c2"]', '"c9"]', 1))
    for signals in other.rglob("signals.csv"):
        signals.write_text(signals.read_text().replace("time,c0,c1,c2", "time,c0,c1,c9", 1))
    path = tmp_path / "good.cttm.npz"
    path.write_bytes(setup["good"])
    before = hashes(tmp_path)
    result = run_cli(["predict", path, other])
    assert_cli_error(result, ["lack channel(s) 'c2'"])
    assert hashes(tmp_path) == before


def test_raster_of_a_model_without_networks_is_one_line(setup, tmp_path):
    path = tmp_path / "good.cttm.npz"
    path.write_bytes(setup["good"])
    result = run_cli(["raster", path, setup["ds"], "--out", tmp_path / "r.png"])
    assert_cli_error(result, ["good.cttm.npz", "PrefixLogisticClassifier", "no spiking networks"])
    assert not (tmp_path / "r.png").exists()
