"""Forged model files that carry a valid digest: the loader's own bounds must refuse them.

The digest is not a signature (docs/architecture.md, "Model files"): whoever can write a
file can write a matching digest. Every file below is forged and then re-signed with the
module's own `digest`, so what refuses it is a bound of the loader, never the digest. Each
refusal is a ModelFileError naming the file and the reason, reached without reading more
than the bound allows.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _kit import assert_names, write_tiny_dataset

from cttm.data.tables import load_dataset
from cttm.exceptions import ModelFileError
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
