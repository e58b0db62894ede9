"""`cttm.data` re-exports every public name of its modules, lazily."""

import importlib
import subprocess
import sys
from pathlib import Path

import cttm.data

MODULES = sorted(p.stem for p in Path(cttm.data.__file__).parent.glob("*.py")
                 if p.stem != "__init__")


def test_all_is_the_union_of_the_modules_public_names():
    expected = set()
    for name in MODULES:
        expected |= set(importlib.import_module(f"cttm.data.{name}").__all__)
    expected -= set(MODULES)  # `segment` the function: the name belongs to its module
    assert set(cttm.data.__all__) == expected
    assert cttm.data.__all__ == sorted(cttm.data.__all__)


def test_every_name_resolves_to_the_defining_modules_object():
    from cttm.data.events import EventSet
    from cttm.data.labels import annotations_from_values

    for name in cttm.data.__all__:
        assert getattr(cttm.data, name) is not None
    assert cttm.data.EventSet is EventSet
    assert cttm.data.annotations_from_values is annotations_from_values
    assert cttm.data.segment.segment.__module__ == "cttm.data.segment"


def test_importing_the_package_imports_no_submodule():
    code = ("import sys, cttm.data; "
            "print(','.join(m for m in sys.modules if m.startswith('cttm.data.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == ""


def test_an_unknown_name_is_an_attribute_error():
    import pytest

    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        cttm.data.nope  # noqa: B018
