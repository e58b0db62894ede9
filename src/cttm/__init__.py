"""cttm: early turn-taking prediction with the Cognitive Turn-taking Model (Zhou & Wachs).

The public surface is listed in ``__all__``; submodules hold the rest.
"""

from cttm._version import __version__
from cttm.config import CTTMConfig
from cttm.exceptions import (
    ConfigError,
    CTTMError,
    DataError,
    DatasetFormatError,
    ModelFileError,
    NotFittedError,
)

__all__ = [
    "__version__",
    "CTTMConfig",
    "CTTMError",
    "ConfigError",
    "DataError",
    "DatasetFormatError",
    "ModelFileError",
    "NotFittedError",
]
