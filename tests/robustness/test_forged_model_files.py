"""Forged model files that carry a valid digest: the loader's own bounds must refuse them.

The digest is not a signature (docs/architecture.md, "Model files"): whoever can write a
file can write a matching digest. Every file below is forged and then re-signed with the
module's own `digest`, so what refuses it is a bound of the loader, never the digest. Each
refusal is a ModelFileError naming the file and the reason, reached without reading more
than the bound allows.
"""

from __future__ import annotations

import json
import struct
import sys
import tracemalloc
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _kit import assert_cli_error, assert_names, run_cli, write_tiny_dataset

from cttm.data.tables import load_dataset
from cttm.exceptions import ModelFileError, ModelOutputError
from cttm.models import _modelfile
from cttm.models._modelfile import digest
from cttm.models.persist import load_model, load_model_file, save_model


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """A tiny dataset and a prefix-lr model fitted on it, saved."""
    from cttm.models.prefix_lr import PrefixLogisticClassifier

    root = tmp_path_factory.mktemp("forged")
    ds = write_tiny_dataset(root / "ds")
    events = load_dataset(ds).events
    model = PrefixLogisticClassifier(taus=(0.5, 1.0), channel_names=events.channel_names,
                                     random_state=0).fit(list(events.X), events.y)
    path = save_model(model, root / "good.cttm.npz")
    return {"ds": ds, "good": path, "X": list(events.X), "model": model}


def _split(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    with np.load(path, allow_pickle=False) as archive:
        members = {k: archive[k] for k in archive.files}
    return json.loads(str(members.pop("__header__"))), members


def _signed(path: Path, header: dict, arrays: dict[str, np.ndarray], *,
            header_text: str | None = None) -> Path:
    """Write `header` and `arrays` with the array list and the digest recomputed."""
    header = dict(header)
    header["arrays"] = {k: {"dtype": v.dtype.str, "shape": list(v.shape)}
                        for k, v in arrays.items()}
    header["sha256"] = digest(header, arrays)
    text = json.dumps(header) if header_text is None else header_text(header)
    np.savez_compressed(path, __header__=np.array(text), **arrays)
    return path


# -- the JSON header's duplicate-key check is linear ----------------------------------------
class _CountingKey(str):
    """A key that counts how often it is hashed or compared: the check's work."""

    work = 0

    def __hash__(self) -> int:
        _CountingKey.work += 1
        return str.__hash__(self)

    def __eq__(self, other: object) -> bool:
        _CountingKey.work += 1
        return str.__eq__(self, other)


def _check_work(n: int) -> int:
    pairs = [(_CountingKey(f"k{i}"), i) for i in range(n)]
    _CountingKey.work = 0
    assert _modelfile._strict_object(pairs) == {f"k{i}": i for i in range(n)}
    return _CountingKey.work


def test_the_duplicate_key_check_does_linear_work():
    """Four times the keys is at most about four times the hashing and comparing."""
    small, large = _check_work(500), _check_work(2000)
    assert 0 < large <= 5 * small, (small, large)


def test_a_header_with_many_keys_loads_and_a_repeated_key_is_named(setup, tmp_path):
    header, arrays = _split(setup["good"])
    header["extra"] = {f"k{i}": i for i in range(20_000)}
    many = _signed(tmp_path / "many.cttm.npz", header, arrays)
    assert load_model_file(many).extra == header["extra"]

    def repeat_a_key(h: dict) -> str:
        text = json.dumps(h)
        return text.replace('"k1": 1,', '"k1": 1, "k7": 70,', 1)
    dupe = _signed(tmp_path / "dupe.cttm.npz", header, arrays, header_text=repeat_a_key)
    with pytest.raises(ModelFileError) as info:
        load_model(dupe)
    assert_names(str(info.value), ["dupe.cttm.npz", "duplicate key", "'k7'"])


# -- the archive directory is bounded before zipfile parses it -------------------------------
def _raw_zip(n_members: int, *, zip64: bool = False, declared: int | None = None) -> bytes:
    """A zip of `n_members` empty stored members, its end record declaring `declared`."""
    local, central = bytearray(), bytearray()
    for i in range(n_members):
        name = f"m{i}.npy".encode()
        offset = len(local)
        local += struct.pack("<4s5H3L2H", b"PK\x03\x04", 20, 0, 0, 0, 0, 0, 0, 0, len(name),
                             0) + name
        central += struct.pack("<4s6H3L5H2L", b"PK\x01\x02", 20, 20, 0, 0, 0, 0, 0, 0, 0,
                               len(name), 0, 0, 0, 0, 0, offset) + name
    count = n_members if declared is None else declared
    start = len(local)
    if not zip64:
        end = struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, count, count, len(central), start,
                          0)
    else:
        at = start + len(central)
        end = struct.pack("<4sQ2H2L4Q", b"PK\x06\x06", 44, 45, 45, 0, 0, count, count,
                          len(central), start)
        end += struct.pack("<4sLQL", b"PK\x06\x07", 0, at, 1)
        end += struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, 0xFFFF, 0xFFFF, 0xFFFFFFFF,
                           0xFFFFFFFF, 0)
    return bytes(local + central + end)


@pytest.fixture
def zipfile_opened(monkeypatch):
    """How often the loader handed an archive to zipfile.ZipFile (which parses it all)."""
    opened = []
    real = zipfile.ZipFile

    def counting(*args, **kwargs):
        opened.append(args[0] if args else kwargs.get("file"))
        return real(*args, **kwargs)
    monkeypatch.setattr(_modelfile.zipfile, "ZipFile", counting)
    return opened


@pytest.mark.parametrize("zip64", [False, True], ids=["zip", "zip64"])
def test_an_archive_with_too_many_members_is_refused_before_zipfile_parses_it(
        tmp_path, zipfile_opened, monkeypatch, zip64):
    monkeypatch.setattr(_modelfile, "MAX_MEMBERS", 50)
    path = tmp_path / "many.cttm.npz"
    path.write_bytes(_raw_zip(51, zip64=zip64))
    with pytest.raises(ModelFileError) as info:
        load_model(path)
    assert_names(str(info.value), ["many.cttm.npz", "51 members", "more than 50"])
    assert zipfile_opened == []


def test_an_end_record_declaring_a_million_members_is_refused_unparsed(tmp_path,
                                                                      zipfile_opened):
    path = tmp_path / "declared.cttm.npz"
    path.write_bytes(_raw_zip(3, zip64=True, declared=1_000_000))
    with pytest.raises(ModelFileError) as info:
        load_model(path)
    assert_names(str(info.value), ["declared.cttm.npz", "1000000 members"])
    assert zipfile_opened == []


def test_a_directory_larger_than_its_members_can_need_is_refused_unparsed(
        tmp_path, zipfile_opened, monkeypatch):
    """Few members, but a directory of long names and extra fields: bounded in bytes."""
    monkeypatch.setattr(_modelfile, "MAX_DIRECTORY_BYTES", 4096)
    path = tmp_path / "wide.cttm.npz"
    path.write_bytes(_raw_zip(200))
    with pytest.raises(ModelFileError) as info:
        load_model(path)
    assert_names(str(info.value), ["wide.cttm.npz", "directory declares", "more than 4096"])
    assert zipfile_opened == []


def test_a_good_file_still_opens_once(setup, zipfile_opened):
    load_model(setup["good"])
    assert len(zipfile_opened) == 1


# -- deeply nested header values --------------------------------------------------------------
TOO_DEEP = "nests lists or objects more than 64 deep"


@pytest.mark.parametrize("depth", [80, 600, 990])
@pytest.mark.parametrize("via", ["api", "cli"])
def test_a_deeply_nested_parameter_is_a_model_file_error(setup, tmp_path, depth, via):
    """Before: RecursionError out of load_model (the CLI said 'internal error')."""
    header, arrays = _split(setup["good"])
    value: object = 0.5
    for _ in range(depth):
        value = [value]
    header["params"]["taus"] = value
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(limit + 4 * depth)  # so the digest of the forgery can be made
    try:
        path = _signed(tmp_path / "deep.cttm.npz", header, arrays)
    finally:
        sys.setrecursionlimit(limit)
    if via == "api":
        with pytest.raises(ModelFileError) as info:
            load_model(path)
        assert_names(str(info.value), ["deep.cttm.npz", TOO_DEEP])
    else:
        assert_cli_error(run_cli(["predict", path, setup["ds"]]), ["deep.cttm.npz", TOO_DEEP])


def test_ordinary_nesting_in_the_extra_section_loads(setup, tmp_path):
    header, arrays = _split(setup["good"])
    value: object = {"leaf": 1}
    for _ in range(20):
        value = {"next": [value]}
    header["extra"] = {"card": value}
    path = _signed(tmp_path / "nested.cttm.npz", header, arrays)
    assert load_model_file(path).extra == header["extra"]


# -- arrays no component uses, and arrays larger than their component can need --------------
def _peak_bytes_while(call) -> tuple[BaseException | None, int]:
    """(the exception `call()` raised, or None; the peak of traced allocations meanwhile)."""
    tracemalloc.start()
    try:
        call()
        error = None
    except Exception as exc:  # returned to the test, which checks it
        error = exc
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    return error, peak


def test_an_unknown_all_zero_array_is_refused_unread(setup, tmp_path):
    """Before: 64 MiB of zeros (a 65 KB file) with a valid digest loaded, and cost its size
    three times over; no component uses the array."""
    header, arrays = _split(setup["good"])
    arrays["junk"] = np.zeros(64 * 2**20, dtype=np.uint8)
    path = _signed(tmp_path / "junk.cttm.npz", header, arrays)
    assert path.stat().st_size < 2**20
    error, peak = _peak_bytes_while(lambda: load_model(path))
    assert isinstance(error, ModelFileError), error
    assert_names(str(error), ["junk.cttm.npz", "['junk']",
                              "not part of a PrefixLogisticClassifier's state"])
    assert peak < 8 * 2**20, peak


def test_an_array_larger_than_its_component_needs_is_refused_unread(setup, tmp_path):
    """A readout's scale must have one entry per feature: a forged 64 MiB one is refused
    from its declared shape, before it is decompressed."""
    header, arrays = _split(setup["good"])
    d = arrays["lr1/mean"].shape[0]
    arrays["lr1/scale"] = np.zeros(8 * 2**20)
    path = _signed(tmp_path / "wide.cttm.npz", header, arrays)
    error, peak = _peak_bytes_while(lambda: load_model(path))
    assert isinstance(error, ModelFileError), error
    assert_names(str(error), ["wide.cttm.npz", "'scale'", f"must have shape ({d},)",
                              "Got (8388608,)"])
    assert peak < 8 * 2**20, peak


def test_a_good_file_reads_each_array_once_and_verifies_every_one(setup, tmp_path,
                                                                   monkeypatch):
    """The lazy reading still covers every array with the digest: an edited array that
    the model would accept is refused by the digest, and each array is read once."""
    reads = []
    real = _modelfile.StoredArrays._load
    monkeypatch.setattr(_modelfile.StoredArrays, "_load",
                        lambda self, name: reads.append(name) or real(self, name))
    model = load_model(setup["good"])
    _, arrays = _split(setup["good"])
    assert sorted(reads) == sorted(arrays)
    np.testing.assert_array_equal(model.predict_proba_taus(setup["X"], [1.0]),
                                  setup["model"].predict_proba_taus(setup["X"], [1.0]))
    header, arrays = _split(setup["good"])
    arrays["lr1/intercept"] = arrays["lr1/intercept"] + 1.0
    edited = tmp_path / "edited.cttm.npz"
    np.savez_compressed(edited, __header__=np.array(json.dumps(header)), **arrays)
    with pytest.raises(ModelFileError, match="SHA-256 digest"):
        load_model(edited)


# -- finite but absurd values: never a silent label ----------------------------------------
def _forge_readouts(setup, tmp_path, name, **changes) -> Path:
    """prefix-lr's readouts with `changes` (array suffix -> function of the array)."""
    header, arrays = _split(setup["good"])
    for key in list(arrays):
        for suffix, change in changes.items():
            if key.startswith("lr") and key.endswith(f"/{suffix}"):
                arrays[key] = change(arrays[key])
    return _signed(tmp_path / name, header, arrays)


def _overflowing_scale(setup, tmp_path) -> Path:
    """A z-score scale of 1e-300 about a mean far from the data: every z overflows to ±inf
    and the regression's sum of opposite infinities is NaN; each value is finite."""
    return _forge_readouts(setup, tmp_path, "scale.cttm.npz",
                           scale=lambda a: np.full_like(a, 1e-300),
                           mean=lambda a: np.where(np.arange(a.size) % 2, 1e10, -1e10))


def test_an_overflowing_scale_is_an_error_naming_the_model_file(setup, tmp_path):
    """Before: `cttm predict` wrote empty P(give) cells and label 0, exit 0."""
    path = _overflowing_scale(setup, tmp_path)
    model = load_model(path)  # every stored value is finite and in bounds
    with pytest.raises(ModelOutputError) as info, warnings.catch_warnings():
        warnings.simplefilter("error")  # the error, not numpy's overflow warning first
        model.predict_with_proba_taus(setup["X"], [1.0])
    assert_names(str(info.value), ["PrefixLogisticClassifier", "non-finite probability",
                                   "event 0 at τ = 1"])
    with pytest.raises(ModelOutputError):
        model.predict_proba(setup["X"][:2])
    out = tmp_path / "pred.tsv"
    assert_cli_error(run_cli(["predict", path, setup["ds"], "--out", out]),
                     ["scale.cttm.npz", "non-finite probability"])
    assert not out.exists()


def test_an_overflowing_scale_stops_the_streaming_predictor(setup, tmp_path):
    from cttm.stream.predictor import StreamingPredictor, StreamingSpec

    model = load_model(_overflowing_scale(setup, tmp_path))
    spec = StreamingSpec(mode="window", channel_names=tuple(model.channel_names_in_),
                         sample_rate_hz=20.0, window_samples=5, method="prefix-lr")
    predictor = StreamingPredictor(model, spec)
    x = setup["X"][0]
    with pytest.raises(ModelOutputError, match="non-finite probability"), \
            warnings.catch_warnings():
        warnings.simplefilter("error")
        predictor.update(x[:10], np.arange(10) / 20.0)


def test_regression_coefficients_that_overflow_are_refused_at_load(setup, tmp_path):
    """Before: the file loaded; its decisions were finite only while the data were small."""
    path = _forge_readouts(setup, tmp_path, "coef.cttm.npz", coef=lambda a: a * 1e308)
    with pytest.raises(ModelFileError) as info:
        load_model(path)
    assert_names(str(info.value), ["coef.cttm.npz", "Σ|coef / scale| overflows"])
    assert_cli_error(run_cli(["predict", path, setup["ds"]]),
                     ["coef.cttm.npz", "Σ|coef / scale| overflows"])


@pytest.fixture(scope="module")
def svm_file(setup, tmp_path_factory):
    """An Ishii model (RBF SVM readout with Platt probabilities), saved."""
    from cttm.models.ishii import IshiiClassifier

    events = load_dataset(setup["ds"]).events
    model = IshiiClassifier(taus=(1.0,), n_features=2, grid=((0, 2), (-2, 0)),
                            random_state=0).fit(list(events.X), events.y,
                                                groups=events.groups)
    return save_model(model, tmp_path_factory.mktemp("svm") / "ishii.cttm.npz")


def test_an_svm_whose_decisions_overflow_is_refused_at_load(svm_file, setup, tmp_path):
    """Dual coefficients of 1e308 and a Platt slope of 0. Before: the file loaded and
    `cttm predict` wrote empty P(give) cells (0·inf), exit 0."""
    header, arrays = _split(svm_file)
    for key in list(arrays):
        if key.endswith("/dual_coef"):
            arrays[key] = np.full_like(arrays[key], 1e308)
        if key.startswith("svm") and key.endswith("/scalars"):
            arrays[key] = arrays[key].copy()
            arrays[key][3] = 0.0  # the Platt slope
    path = _signed(tmp_path / "svm.cttm.npz", header, arrays)
    with pytest.raises(ModelFileError) as info:
        load_model(path)
    assert_names(str(info.value), ["svm.cttm.npz", "Σ|dual_coef| + |intercept|"])
    assert_cli_error(run_cli(["predict", path, setup["ds"]]),
                     ["svm.cttm.npz", "Σ|dual_coef| + |intercept|"])


def test_predict_data_and_the_streaming_predictor_refuse_a_non_finite_probability(setup):
    """Whatever the estimator (here one whose contract method is replaced, as a method
    with its own override could be), a NaN never becomes a label downstream."""
    from cttm.deploy import PredictionInput, predict_data
    from cttm.stream.predictor import StreamingPredictor, StreamingSpec

    model = load_model(setup["good"])

    def nan_proba(X, taus):
        return (np.zeros((len(taus), len(X)), dtype=np.int64),
                np.full((len(taus), len(X), 2), np.nan))
    model.predict_with_proba_taus = nan_proba
    model.predict_proba = lambda X, tau=None: np.full((len(X), 2), np.nan)
    events = load_dataset(setup["ds"]).events
    data = PredictionInput(X=tuple(events.X), channel_names=tuple(events.channel_names),
                           sample_rate_hz=float(events.sample_rate_hz),
                           table=pd.DataFrame({"subject": events.subjects}), y=None,
                           source="tiny")
    with pytest.raises(ModelOutputError, match="PrefixLogisticClassifier.*non-finite"):
        predict_data(model, data)
    spec = StreamingSpec(mode="window", channel_names=tuple(model.channel_names_in_),
                         sample_rate_hz=20.0, window_samples=5, method="prefix-lr")
    with pytest.raises(ModelOutputError, match="PrefixLogisticClassifier.*non-finite"):
        StreamingPredictor(model, spec).update(setup["X"][0][:10], np.arange(10) / 20.0)
