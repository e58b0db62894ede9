"""The exception tree of cttm: every error the library raises on purpose derives from CTTMError."""

from __future__ import annotations

import re

__all__ = [
    "CTTMError",
    "ConfigError",
    "DataError",
    "DatasetFormatError",
    "ModelFileError",
    "ModelOutputError",
    "NotFittedError",
    "OptionalDependencyError",
]


# NumPy 2 scalars repr as "np.float64(1.5)"; a message shows the number a user typed.
_NUMPY_REPR = re.compile(r"\bnp\.(?:float|int|uint|bool|complex|str)_?\d*\(([^()]*)\)")


class CTTMError(Exception):
    """Base class of all errors raised deliberately by cttm.

    A message never shows NumPy's scalar repr: ``np.float64(-1.0)`` reads as ``-1.0``.
    """

    def __init__(self, *args: object) -> None:
        if args and isinstance(args[0], str):
            args = (_NUMPY_REPR.sub(r"\1", args[0]), *args[1:])
        super().__init__(*args)


class ConfigError(CTTMError, ValueError):
    """A configuration value or estimator parameter is invalid."""


class DataError(CTTMError, ValueError):
    """Input data are invalid: wrong shape, non-finite values, unknown labels, ..."""


class DatasetFormatError(DataError):
    """A dataset file on disk is malformed; the message names the file and row."""


class ModelFileError(CTTMError, ValueError):
    """A saved model file is corrupt, tampered with or from an incompatible version."""


class ModelOutputError(CTTMError, ValueError):
    """A fitted model gave an answer that cannot be used (a non-finite probability): its
    fitted state is broken, e.g. forged or overflowing values in a model file."""


class NotFittedError(CTTMError, ValueError, AttributeError):
    """An estimator was used before `fit`.

    Subclasses ValueError and AttributeError like scikit-learn's NotFittedError, so code
    written against scikit-learn's contract keeps working.
    """


class OptionalDependencyError(CTTMError, ImportError):
    """An optional dependency is missing; the message says which extra to install."""
