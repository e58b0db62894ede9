"""Model files: every estimator round-trips exactly; damaged or forged files are refused.

Each refusal is a ModelFileError naming the file and the reason, raised before anything
from the file runs. "Forged" files below recompute the digest as an attacker could: the
digest is not a signature, so the checks of shapes and bounds must hold on their own.
"""

from __future__ import annotations

import io
import json
import pickle
import tracemalloc
import zipfile
import zlib

import numpy as np
import pytest

from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig
from cttm.data.synthetic import SimulatorConfig, simulate
from cttm.exceptions import ModelFileError
from cttm.models import (
    CTTMClassifier,
    CTTMPlusClassifier,
    DTWClassifier,
    IshiiClassifier,
    PrefixLogisticClassifier,
    SNNPNGClassifier,
    SNNStringsClassifier,
    load_model,
    save_model,
)
from cttm.models._modelfile import MAX_BYTES, digest
from cttm.models.persist import load_model_file

FAST = CTTMConfig(features=FeatureConfig(n_selected=3),
                  training=TrainingConfig(n_presentations=60))
TAUS = (0.3, 1.0)


@pytest.fixture(scope="module")
def events():
    return simulate(SimulatorConfig(n_subjects=3, n_trials=1), seed=11).events


def _fit(model, events):
    return model.fit(list(events.X), events.y, groups=events.groups)


MAKERS = {
    "cttm": lambda ev: CTTMClassifier(FAST, taus=TAUS, channel_names=ev.channel_names,
                                      sample_rate_hz=20.0, random_state=0),
    "cttm-average": lambda ev: CTTMClassifier(FAST, taus=TAUS, fusion="average",
                                              random_state=0),
    "cttm-one-svm": lambda ev: CTTMClassifier(FAST, taus=TAUS, per_tau=False, random_state=0),
    "dtw": lambda ev: DTWClassifier(n_templates=4, n_features=3, random_state=0,
                                    channel_names=ev.channel_names),
    "ishii": lambda ev: IshiiClassifier(taus=TAUS, n_features=3, random_state=0),
    "ishii-4": lambda ev: IshiiClassifier(taus=TAUS, n_features=3, search="path",
                                          neighbourhood=4, random_state=0),
    "snn-png": lambda ev: SNNPNGClassifier(FAST, taus=TAUS, n_templates=3, random_state=0),
    "snn-strings": lambda ev: SNNStringsClassifier(FAST, taus=TAUS, n_templates=3,
                                                   random_state=0),
    "prefix-lr": lambda ev: PrefixLogisticClassifier(taus=TAUS, channel_names=ev.channel_names,
                                                     sample_rate_hz=20.0, random_state=0),
    # CTTM+ with m, descriptor and readout chosen per τ among candidates; with one front end
    # per τ and the logistic readout; with the paper's SVM on the tail-less NHNF.
    "cttm-plus": lambda ev: CTTMPlusClassifier(
        FAST, taus=TAUS, n_features=(2, 3), descriptor=("nhnf", "windowed"),
        readout=("svm-macro", "lr"), channel_names=ev.channel_names, sample_rate_hz=20.0,
        search="path", random_state=0),
    "cttm-plus-per-tau-lr": lambda ev: CTTMPlusClassifier(
        FAST, taus=TAUS, selection="per-tau", n_features=2, descriptor="input", readout="lr",
        random_state=0),
    "cttm-plus-svm": lambda ev: CTTMPlusClassifier(
        FAST, taus=TAUS, selection="events", n_features=2, descriptor="nhnf-no-tail",
        readout="svm", random_state=0),
}


@pytest.fixture(scope="module")
def fitted(events):
    return {name: _fit(make(events), events) for name, make in MAKERS.items()}


@pytest.mark.parametrize("name", list(MAKERS))
def test_round_trip_gives_identical_labels_and_probabilities(tmp_path, fitted, events, name):
    model = fitted[name]
    path = save_model(model, tmp_path / f"{name}.cttm.npz")
    back = load_model(path)
    assert type(back) is type(model) and back.get_params(deep=False).keys() == \
        model.get_params(deep=False).keys()
    queries = list(events.X[:12])
    for tau in TAUS:
        cut = [x[: max(1, int(np.ceil(tau * len(x) - 1e-9)))] for x in queries]
        np.testing.assert_array_equal(back.predict_proba(cut, tau=tau),
                                      model.predict_proba(cut, tau=tau))
        np.testing.assert_array_equal(back.predict(cut, tau=tau), model.predict(cut, tau=tau))
    for got, want in zip(back.predict_with_proba_taus(queries, TAUS),
                         model.predict_with_proba_taus(queries, TAUS), strict=True):
        np.testing.assert_array_equal(got, want)
    assert back.n_channels_in_ == model.n_channels_in_
    assert back.sample_rate_hz_ == model.sample_rate_hz_
    if model.channel_names_in_ is None:
        assert back.channel_names_in_ is None
    else:
        assert back.channel_names_in_.tolist() == model.channel_names_in_.tolist()
        order = back.column_order(list(reversed(model.channel_names_in_)))
        np.testing.assert_array_equal(order, model.column_order(
            list(reversed(model.channel_names_in_))))


def test_cttm_plus_keeps_its_choices_front_ends_and_readouts(tmp_path, fitted, events):
    """Every choice CTTM+ made per τ comes back, with readouts of the same kind and the same
    front end per τ; the three variants cover both readouts and one front end per τ."""
    from cttm.models.prefix_lr import LogisticState
    from cttm.models.svm import RBFSVMState

    kinds = set()
    for name in ("cttm-plus", "cttm-plus-per-tau-lr", "cttm-plus-svm"):
        model = fitted[name]
        back = load_model(save_model(model, tmp_path / f"{name}.cttm.npz"))
        assert back.choices_ == model.choices_ and back.fold_info() == model.fold_info()
        assert [type(r) for r in back.readouts_] == [type(r) for r in model.readouts_]
        kinds |= {type(r) for r in back.readouts_}
        assert len(back.fronts_) == len(model.fronts_) == (2 if "per-tau" in name else 1)
        for tau in TAUS:
            a, b = model.front_end(tau), back.front_end(tau)
            assert list(a.extractor.selected_names_) == list(b.extractor.selected_names_)
            np.testing.assert_array_equal(a.bank.networks[0].weights, b.bank.networks[0].weights)
    assert kinds == {LogisticState, RBFSVMState}
    assert [c["m"] for c in fitted["cttm-plus"].choices_] == [3, 3]  # the bank's last network


def _cttm_plus_edits():
    def choice(key, value, t=0):
        return lambda h: h["fitted"]["choices"][t].update({key: value})
    return [
        (choice("descriptor", "input"), "not among the candidates"),
        (choice("m", 2), "takes 600 columns; its choice \\(windowed, m = 2\\) gives 400"),
        (choice("readout", "lr"), "logistic regression"),
        (choice("tau", 0.5), "not among the candidates"),
        (lambda h: h["fitted"].update(n_fronts=2), "front end"),
        (lambda h: h["fitted"].update(n_windows=5), "windows"),
        (lambda h: h["fitted"]["choices"].pop(), "readout choices"),
        (lambda h: h["params"].update(n_windows=10**6), "n_windows"),
        (lambda h: h["params"].update(descriptor=["nhnf", "magic"]), "descriptor"),
        (lambda h: h["params"].update(n_features=[2, 0]), "n_features"),
        (lambda h: h["params"].update(selection="per-tau"), "front end"),
    ]


@pytest.mark.parametrize("edit,needle", _cttm_plus_edits())
def test_a_forged_cttm_plus_file_is_refused_naming_it(tmp_path, fitted, edit, needle):
    """Forged (digest recomputed): each τ's choice must be among the candidates and fit
    its readout; parameters are bounded."""
    path = save_model(fitted["cttm-plus"], tmp_path / "m.cttm.npz")
    header = _header(path)
    edit(header)
    forged = _rewrite(path, tmp_path / "forged.npz", header=header, resign=True)
    with pytest.raises(ModelFileError, match=needle) as info:
        load_model(forged)
    assert str(forged) in str(info.value)


def test_a_tampered_or_truncated_cttm_plus_file_is_refused_naming_it(tmp_path, fitted):
    path = save_model(fitted["cttm-plus"], tmp_path / "m.cttm.npz")
    header = _header(path)
    header["fitted"]["choices"][1]["descriptor"] = "windowed"
    edited = _rewrite(path, tmp_path / "edited.npz", header=header)
    # Arrays are read as the rebuild asks for them, so a choice the arrays contradict is
    # refused by the rebuild's checks before the digest (over every array) is compared.
    with pytest.raises(ModelFileError, match="SHA-256 digest|cannot be rebuilt") as info:
        load_model(edited)
    assert str(edited) in str(info.value)
    arrays = _members(path)
    key = next(k for k in arrays if k.startswith("readout1/") and k.endswith("dual_coef"))
    changed = _rewrite(path, tmp_path / "changed.npz", arrays={key: arrays[key] * 2})
    with pytest.raises(ModelFileError, match="altered or corrupted") as info:
        load_model(changed)
    assert str(changed) in str(info.value)
    data = path.read_bytes()
    bad = tmp_path / "short.npz"
    for size in (0, 10, len(data) // 3, len(data) - 1):
        bad.write_bytes(data[:size])
        with pytest.raises(ModelFileError, match=str(bad)):
            load_model(bad)


def test_several_svms_per_tau_and_one_svm_for_all_taus_are_stored(fitted):
    assert [len(row) for row in fitted["cttm-average"].svms_] == [3, 3]
    assert [len(row) for row in fitted["cttm-one-svm"].svms_] == [1]


def test_extra_section_round_trips_and_is_covered_by_the_digest(tmp_path, fitted):
    extra = {"card": {"dataset": "sim", "counts": [3, 4]}, "stream": {"window_s": 2.5}}
    path = save_model(fitted["prefix-lr"], tmp_path / "m.cttm.npz", extra=extra)
    model, header, got, sha = load_model_file(path)
    assert got == extra and header["extra"] == extra and len(sha) == 64
    assert isinstance(model, PrefixLogisticClassifier)
    header["extra"]["stream"]["window_s"] = 99.0
    _rewrite(path, tmp_path / "edited.npz", header=header)
    with pytest.raises(ModelFileError, match="SHA-256"):
        load_model(tmp_path / "edited.npz")
    with pytest.raises(ModelFileError, match="not JSON-serialisable"):
        save_model(fitted["prefix-lr"], tmp_path / "x.npz", extra={"bad": object()})


def test_saving_an_unfitted_or_foreign_estimator_is_refused(tmp_path):
    from sklearn.linear_model import LogisticRegression

    from cttm.exceptions import NotFittedError
    with pytest.raises(NotFittedError):
        save_model(PrefixLogisticClassifier(), tmp_path / "m.npz")
    with pytest.raises(ModelFileError, match="Cannot save a LogisticRegression"):
        save_model(LogisticRegression(), tmp_path / "m.npz")


# -- helpers to damage files ---------------------------------------------------------------------
def _members(path):
    with np.load(path, allow_pickle=False) as archive:
        return {k: archive[k] for k in archive.files}


def _rewrite(src, dst, *, header=None, arrays=None, resign=False):
    """Copy a model file with a new header and/or arrays; `resign` recomputes the digest."""
    members = _members(src)
    stored = json.loads(str(members.pop("__header__")))
    head = stored if header is None else header
    if arrays is not None:
        members.update(arrays)
    if resign:
        if "arrays" in head:
            head["arrays"] = {k: {"dtype": v.dtype.str, "shape": list(v.shape)}
                              for k, v in members.items()}
        head["sha256"] = digest(head, members)
    np.savez_compressed(dst, __header__=np.array(json.dumps(head)), **members)
    return dst


def _header(path):
    return json.loads(str(_members(path)["__header__"]))


# -- integrity: each case below was accepted or crashed before -----------------------------------
def test_a_header_edit_is_detected(tmp_path, fitted):
    """The digest covers the header: a changed parameter is refused, not used (by the
    rebuild's checks where the arrays contradict it, else by the digest)."""
    path = save_model(fitted["cttm"], tmp_path / "m.cttm.npz")
    header = _header(path)
    header["params"]["fusion"] = "average"
    _rewrite(path, tmp_path / "edited.npz", header=header)
    with pytest.raises(ModelFileError, match="cannot be rebuilt.*SVMs"):
        load_model(tmp_path / "edited.npz")
    header = _header(path)
    header["params"]["random_state"] = 5  # nothing contradicts it: only the digest can tell
    _rewrite(path, tmp_path / "edited.npz", header=header)
    with pytest.raises(ModelFileError, match="SHA-256 digest"):
        load_model(tmp_path / "edited.npz")


def test_an_array_edit_is_detected(tmp_path, fitted):
    path = save_model(fitted["ishii"], tmp_path / "m.cttm.npz")
    arrays = _members(path)
    key = next(k for k in arrays if k.endswith("dual_coef"))
    _rewrite(path, tmp_path / "edited.npz", arrays={key: arrays[key] * 2})
    with pytest.raises(ModelFileError, match="altered or corrupted"):
        load_model(tmp_path / "edited.npz")


@pytest.mark.parametrize("target,change", [
    ("support_vectors", lambda a: np.hstack([a, a[:, :2]])),
    ("support_vectors|dual_coef", lambda a: a[:-1]),
    ("dual_coef", lambda a: np.concatenate([a, a])),
    ("selected_indices", lambda a: a + 10_000),
    ("selected_indices", lambda a: a[:, None]),
])
def test_forged_shapes_are_refused_before_anything_runs(tmp_path, fitted, target, change):
    path = save_model(fitted["cttm"], tmp_path / "m.cttm.npz")
    arrays = _members(path)
    key = next(k for k in arrays if k.endswith(target.split("|")[0]))
    _rewrite(path, tmp_path / "forged.npz", arrays={key: change(arrays[key])}, resign=True)
    with pytest.raises(ModelFileError, match=target):
        load_model(tmp_path / "forged.npz")


def test_a_shape_that_disagrees_with_the_header_is_refused(tmp_path, fitted):
    path = save_model(fitted["cttm"], tmp_path / "m.cttm.npz")
    header = _header(path)
    key = next(k for k in header["arrays"] if k.endswith("support_vectors"))
    arrays = _members(path)
    _rewrite(path, tmp_path / "lying.npz", arrays={key: arrays[key][:-1]})
    with pytest.raises(ModelFileError, match=r"support_vectors.*the header says"):
        load_model(tmp_path / "lying.npz")


@pytest.mark.parametrize("edit,needle", [
    (lambda h: h["params"]["config"]["value"]["descriptor"].update(tail_ms=10_000_000),
     "tail_ms"),
    (lambda h: h["params"]["config"]["value"]["descriptor"].update(tail_ms="50"), "tail_ms"),
    (lambda h: h["params"]["config"]["value"]["quantize"].update(n_levels=True), "n_levels"),
    (lambda h: h["params"].update(n_jobs=10**9), "n_jobs"),
    (lambda h: h["params"].update(neighbourhood=6), "neighbourhood"),
    (lambda h: h["params"].update(neighbourhood=4.0), "neighbourhood"),
    (lambda h: h["params"].update(taus=[0.3, 7.0]), "taus"),
    (lambda h: h["params"].update(surprise=1), "parameters"),
    (lambda h: h.update(estimator="os.system"), "unknown estimator"),
    (lambda h: h["fitted"].update(n_channels_in=3), "channels"),
    (lambda h: h["fitted"].update(svm_shape=[9, 9]), "SVMs"),
])
def test_header_values_are_checked_with_bounds(tmp_path, fitted, edit, needle):
    path = save_model(fitted["cttm"], tmp_path / "m.cttm.npz")
    header = _header(path)
    edit(header)
    _rewrite(path, tmp_path / "forged.npz", header=header, resign=True)
    with pytest.raises(ModelFileError, match=needle):
        load_model(tmp_path / "forged.npz")


def test_a_flipped_byte_anywhere_is_refused_or_changes_nothing(tmp_path, fitted, events):
    """Every byte the model depends on is covered (CRC, then digest); the few a zip archive
    keeps for itself (timestamps, version fields) may change without effect."""
    model = fitted["prefix-lr"]
    path = save_model(model, tmp_path / "m.cttm.npz")
    data = path.read_bytes()
    bad = tmp_path / "flipped.npz"
    rng = np.random.default_rng(0)
    offsets = sorted(set(rng.integers(0, len(data), size=80).tolist()) | {40, len(data) - 30})
    expected = model.predict_proba(list(events.X[:5]))
    refused = 0
    for offset in offsets:
        flipped = bytearray(data)
        flipped[offset] ^= 0xFF
        bad.write_bytes(bytes(flipped))
        try:
            back = load_model(bad)
        except ModelFileError as exc:
            assert str(bad) in str(exc)
            refused += 1
        else:
            np.testing.assert_array_equal(back.predict_proba(list(events.X[:5])), expected)
    assert refused >= 0.9 * len(offsets)


def test_a_flipped_byte_inside_a_deflated_member_is_a_model_file_error(tmp_path, fitted,
                                                                     events):
    """Before: zlib.error escaped. A flip in the unused padding bits of a stream's last
    byte leaves the decompressed bytes (CRC, digest) unchanged, so the model may load:
    then it must predict exactly as before."""
    model = fitted["cttm"]
    path = save_model(model, tmp_path / "m.cttm.npz")
    with zipfile.ZipFile(path) as zf:
        info = max(zf.infolist(), key=lambda i: i.compress_size)
    data = bytearray(path.read_bytes())
    start = info.header_offset + 30 + len(info.filename.encode())
    bad = tmp_path / "flipped.npz"
    expected = model.predict_proba(list(events.X[:4]))
    refused = 0
    offsets = range(0, info.compress_size, max(1, info.compress_size // 40))
    for k in offsets:
        flipped = bytearray(data)
        flipped[start + k] ^= 0x5A
        bad.write_bytes(bytes(flipped))
        try:
            back = load_model(bad)
        except ModelFileError as exc:
            assert "corrupt" in str(exc) and str(bad) in str(exc)
            refused += 1
        else:
            np.testing.assert_array_equal(back.predict_proba(list(events.X[:4])), expected)
    assert refused >= len(offsets) - 1


def test_truncated_files_are_refused(tmp_path, fitted):
    path = save_model(fitted["cttm"], tmp_path / "m.cttm.npz")
    data = path.read_bytes()
    bad = tmp_path / "short.npz"
    for size in (0, 10, len(data) // 2, len(data) - 1):
        bad.write_bytes(data[:size])
        with pytest.raises(ModelFileError, match=str(bad)):
            load_model(bad)


def test_a_header_that_is_not_an_object_is_refused(tmp_path, fitted):
    path = save_model(fitted["cttm"], tmp_path / "m.cttm.npz")
    members = _members(path)
    members.pop("__header__")
    for text, needle in (("[1, 2]", "not an object"), ('"text"', "not an object"),
                         ("{", "not valid JSON"), ('{"a": NaN}', "not valid JSON")):
        np.savez(tmp_path / "h.npz", __header__=np.array(text), **members)
        with pytest.raises(ModelFileError, match=needle):
            load_model(tmp_path / "h.npz")


@pytest.mark.parametrize("key", ["format", "format_version", "estimator", "params", "fitted",
                                 "arrays", "sha256"])
def test_missing_header_keys_are_refused(tmp_path, fitted, key):
    path = save_model(fitted["prefix-lr"], tmp_path / "m.cttm.npz")
    header = _header(path)
    del header[key]
    _rewrite(path, tmp_path / "partial.npz", header=header, resign=key != "sha256")
    with pytest.raises(ModelFileError, match="partial.npz"):
        load_model(tmp_path / "partial.npz")


def test_plain_npy_pickle_and_object_arrays_are_refused(tmp_path):
    np.save(tmp_path / "plain.npy", np.zeros(3))
    with pytest.raises(ModelFileError, match="single .npy array"):
        load_model(tmp_path / "plain.npy")
    (tmp_path / "p.pkl").write_bytes(pickle.dumps({"model": [1, 2]}))
    with pytest.raises(ModelFileError, match="pickle"):
        load_model(tmp_path / "p.pkl")
    np.savez(tmp_path / "obj.npz", __header__=np.array(json.dumps({"format": "cttm-model"})),
             payload=np.array([{"a": 1}], dtype=object))
    with pytest.raises(ModelFileError, match="cttm-model|object|pickle|format"):
        load_model(tmp_path / "obj.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ModelFileError, match="no header"):
        load_model(tmp_path / "other.npz")
    with pytest.raises(ModelFileError, match="no such model file"):
        load_model(tmp_path / "missing.npz")
    with pytest.raises(ModelFileError, match="not a file"):
        load_model(tmp_path)


def test_an_object_array_listed_in_a_valid_header_is_refused(tmp_path, fitted):
    path = save_model(fitted["prefix-lr"], tmp_path / "m.cttm.npz")
    header = _header(path)
    header["arrays"]["payload"] = {"dtype": "|O", "shape": [1]}
    members = _members(path)
    members.pop("__header__")
    np.savez(tmp_path / "obj.npz", __header__=np.array(json.dumps(header)),
             payload=np.array([{"a": 1}], dtype=object), **members)
    with pytest.raises(ModelFileError, match="only little-endian numbers|pickle"):
        load_model(tmp_path / "obj.npz")


def test_an_old_format_file_names_its_version(tmp_path, fitted):
    path = save_model(fitted["prefix-lr"], tmp_path / "m.cttm.npz")
    header = _header(path)
    header["format_version"] = 1
    _rewrite(path, tmp_path / "v1.npz", header=header)
    with pytest.raises(ModelFileError, match="format version 1.*retrain"):
        load_model(tmp_path / "v1.npz")


def _zip_bomb(path, n_bytes):
    """An archive with one .npy member of `n_bytes` zeros, deflated in a stream."""
    head = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        head, {"descr": "|u1", "fortran_order": False, "shape": (n_bytes,)})
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED,
                         compresslevel=9) as zf, zf.open("bomb.npy", "w", force_zip64=True) as fh:
        fh.write(head.getvalue())
        chunk = bytes(2**22)
        for _ in range(n_bytes // len(chunk)):
            fh.write(chunk)
    return path


def test_a_zip_bomb_is_refused_before_decompressing(tmp_path):
    bomb = _zip_bomb(tmp_path / "bomb.npz", MAX_BYTES + 2**24)
    assert bomb.stat().st_size < MAX_BYTES // 100
    tracemalloc.start()
    try:
        with pytest.raises(ModelFileError, match="zip bomb"):
            load_model(bomb)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 32 * 2**20


def test_a_member_that_inflates_beyond_its_declared_size_is_refused(tmp_path, fitted):
    path = save_model(fitted["prefix-lr"], tmp_path / "m.cttm.npz")
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as zf:
        info = max(zf.infolist(), key=lambda i: i.file_size)
    # shrink the declared size in the central directory: reading stops there (CRC fails)
    pos = data.find(info.filename.encode(), data.find(b"PK\x01\x02"))
    entry = data.rfind(b"PK\x01\x02", 0, pos)
    data[entry + 24:entry + 28] = (info.file_size // 2).to_bytes(4, "little")
    (tmp_path / "lying.npz").write_bytes(bytes(data))
    with pytest.raises(ModelFileError, match="lying.npz"):
        load_model(tmp_path / "lying.npz")


def test_garbage_inside_a_stored_member_is_refused(tmp_path):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("__header__.npy", zlib.compress(b"x" * 100))
    (tmp_path / "g.npz").write_bytes(buf.getvalue())
    with pytest.raises(ModelFileError, match="header cannot be read.*corrupt"):
        load_model(tmp_path / "g.npz")


def test_cttm_plus_files_keep_their_search_and_old_files_load_as_exhaustive(tmp_path, fitted,
                                                                             events):
    """A file records the SVM search the model ran; files written before CTTM+ had the
    option (no 'search' parameter, no search in its choices) ran the exhaustive search
    and load as such, predicting as written."""
    model = fitted["cttm-plus"]
    path = save_model(model, tmp_path / "new.cttm.npz")
    back = load_model(path)
    assert back.search == model.search == "path"
    assert [c["search"] for c in back.choices_] == ["path", "path"]
    header = _header(path)
    del header["params"]["search"]
    for choice in header["fitted"]["choices"]:
        del choice["search"]
        for entry in choice["tried"]:
            for key in ("start", "points_scored", "C", "gamma"):
                entry.pop(key, None)
    old = load_model(_rewrite(path, tmp_path / "old.npz", header=header, resign=True))
    assert old.search == "exhaustive" and "search" not in old.choices_[0]
    queries = list(events.X[:12])
    for got, want in zip(old.predict_with_proba_taus(queries, TAUS),
                         model.predict_with_proba_taus(queries, TAUS), strict=True):
        np.testing.assert_array_equal(got, want)


def test_files_keep_the_path_neighbourhood_and_old_files_load_with_8(tmp_path, fitted,
                                                                      events):
    """A file records the climb's neighbourhood (parameter and each τ's search record);
    files written before the option (no 'neighbourhood' anywhere) ran the 8-neighbour
    climb and load as such, predicting as written."""
    model = fitted["ishii-4"]
    path = save_model(model, tmp_path / "new.cttm.npz")
    back = load_model(path)
    assert back.neighbourhood == model.neighbourhood == 4
    assert [r["neighbourhood"] for r in back.search_] == [4, 4]
    header = _header(path)
    del header["params"]["neighbourhood"]
    for record in header["fitted"]["search"]:
        del record["neighbourhood"]
    old = load_model(_rewrite(path, tmp_path / "old.npz", header=header, resign=True))
    assert old.neighbourhood == 8 and "neighbourhood" not in old.search_[0]
    queries = list(events.X[:12])
    for got, want in zip(old.predict_with_proba_taus(queries, TAUS),
                         model.predict_with_proba_taus(queries, TAUS), strict=True):
        np.testing.assert_array_equal(got, want)
