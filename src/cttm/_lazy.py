"""Names a package re-exports from its modules, each imported when first used.

`cttm`, `cttm.data` and `cttm.models` list their public names as name → defining module;
`lazy_attributes` gives the module-level ``__getattr__`` and ``__dir__`` (PEP 562) that
import the defining module on first access, so importing a package imports none of its
heavy parts.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from importlib import import_module
from typing import Any

__all__ = ["lazy_attributes"]


def lazy_attributes(package: str, targets: Mapping[str, str]) -> tuple[
        Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for `package`, whose names live in `targets`' modules."""

    def __getattr__(name: str) -> Any:
        if name in targets:
            value = getattr(import_module(targets[name]), name)
            vars(sys.modules[package])[name] = value  # later lookups skip this hook
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(targets))

    return __getattr__, __dir__
