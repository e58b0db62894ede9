"""The 6-kernel filter bank of §V-B (Morency 2008) and the `<channel>_<filter>` encodings.

Each channel of the normalised signal is convolved with six 1-D kernels (docs/methods.md §2):
a *true* convolution (the kernel is flipped), so with kernel k of half-width c

    centred:  y[t] = Σ_j k[j] · x[t + c − j]          (looks c samples ahead)
    causal:   y[t] = Σ_j k[j] · x[t − j]              (= centred output shifted by c)

Samples outside the observed signal take the value of the nearest observed sample
(edge-replicate padding), so the output has the input's length.

Prefixes. Filters only ever see the samples they are given: a τ-prefix is filtered on its
own, padded at the cut with its last sample. With the default centred alignment the last
c = 2 outputs of a prefix therefore differ from the same samples of the fully filtered
event (a prefix's encoding is *not* a truncation of the full event's encoding), but they
never depend on any sample after the cut. With ``alignment="causal"`` every output uses
samples ≤ t only, so a prefix's encoding is exactly the truncation of the full encoding.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cttm._types import FloatArray
from cttm.config import FILTER_NAMES
from cttm.exceptions import ConfigError, DataError

__all__ = [
    "FILTER_KERNELS",
    "filter_reach",
    "FILTER_NAMES",
    "apply_filter",
    "filter_bank",
    "encoding_name",
    "encoding_names",
    "split_encoding_name",
]

# Kernels of docs/methods.md §2, written in the order np.convolve expects (it flips them).
# The Gabor numbers are hard-coded: the first author's FilterBank.py builds them from
# Gabor parameters that, at this 5-tap size, degenerate to exactly these values, so the
# numbers themselves are the specification.
FILTER_KERNELS: dict[str, FloatArray] = {
    "identity": np.array([1.0]),
    "sobel": np.array([-1.0, 0.0, 1.0]),
    "canny": np.array([-0.25, -0.5, 0.0, 0.5, 0.25]),
    "log": np.array([-0.25, 0.0, 0.5, 0.0, -0.25]),
    "gabor1": np.array([0.07076637, 0.2444604, 0.36954646, 0.2444604, 0.07076637]),
    "gabor2": np.array([-0.30382074, 0.711625, -0.00138604, 0.82928317, -0.23570139]),
}
for _kernel in FILTER_KERNELS.values():
    _kernel.flags.writeable = False

_ALIGNMENTS = ("centred", "causal")


def _check_filter(name: str) -> FloatArray:
    try:
        return FILTER_KERNELS[name]
    except KeyError:
        raise ConfigError(f"Unknown filter {name!r}; known filters are {FILTER_NAMES}.") from None


def filter_reach(name: str, *, alignment: str = "centred") -> tuple[int, int]:
    """(samples before t, samples after t) that output t of a filter reads.

    >>> filter_reach("canny"), filter_reach("canny", alignment="causal")
    ((2, 2), (4, 0))
    """
    width = _check_filter(name).size
    if alignment not in _ALIGNMENTS:
        raise ConfigError(
            f"The 'alignment' parameter must be 'centred' or 'causal'. Got {alignment!r}."
        )
    half = (width - 1) // 2
    return (half, half) if alignment == "centred" else (width - 1, 0)


def apply_filter(x: FloatArray, name: str, *, alignment: str = "centred") -> FloatArray:
    """Convolve every channel of `x` with one kernel of the bank, along time.

    Parameters
    ----------
    x : ndarray of shape (L, M) or (L,)
        A (normalised) event matrix, time-major; L ≥ 1. Any further axes (L, B, M) are
        filtered elementwise along time as independent signals (a batch of equal-length
        windows), with the same bits as one call per signal.
    name : str
        One of FILTER_NAMES.
    alignment : {"centred", "causal"}
        "centred" (the paper's convolution, padded (len−1)/2 each side) or "causal"
        (padded len−1 on the left only: output t uses samples ≤ t, a lag of (len−1)/2).

    Returns
    -------
    ndarray of the same shape as `x`

    Examples
    --------
    >>> apply_filter(np.array([0.0, 1.0, 2.0, 3.0]), "sobel").tolist()
    [-1.0, -2.0, -2.0, -1.0]
    >>> apply_filter(np.array([0.0, 1.0, 2.0, 3.0]), "sobel", alignment="causal").tolist()
    [0.0, -1.0, -2.0, -2.0]
    """
    kernel = _check_filter(name)
    if alignment not in _ALIGNMENTS:
        raise ConfigError(
            f"The 'alignment' parameter must be 'centred' or 'causal'. Got {alignment!r}."
        )
    arr = np.asarray(x, dtype=np.float64)
    squeeze = arr.ndim == 1
    if squeeze:
        arr = arr[:, None]
    if arr.ndim < 2 or arr.shape[0] == 0:
        raise DataError(f"apply_filter expects a non-empty (L, M) array. Got shape {arr.shape}.")
    width = kernel.size
    before, after = filter_reach(name, alignment=alignment)
    length = arr.shape[0]
    # Edge-replicate padding (as np.pad(mode="edge"), without its per-call overhead).
    padded = np.empty((length + before + after, *arr.shape[1:]))
    padded[before : before + length] = arr
    padded[:before] = arr[0]
    padded[before + length :] = arr[-1]
    out = np.zeros_like(arr)
    # True convolution: out[t] = Σ_j k[j] · padded[t + width − 1 − j]. Summed in a fixed
    # order (j ascending) so every caller gets bit-identical values.
    for j in range(width):
        start = width - 1 - j
        out += kernel[j] * padded[start : start + length]
    return out[:, 0] if squeeze else out


def filter_bank(
    x: FloatArray, filters: Sequence[str] = FILTER_NAMES, *, alignment: str = "centred"
) -> FloatArray:
    """All encodings of an event: every channel through every filter.

    Parameters
    ----------
    x : ndarray of shape (L, M)
    filters : sequence of str
        Filter names, in output order.
    alignment : {"centred", "causal"}

    Returns
    -------
    ndarray of shape (L, M · F)
        Channel-major: column ``m · F + f`` is channel m through filter f, matching
        `encoding_names(channels, filters)`.
    """
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 2:
        raise DataError(f"filter_bank expects an (L, M) array. Got shape {arr.shape}.")
    stacked = np.stack([apply_filter(arr, f, alignment=alignment) for f in filters], axis=2)
    return stacked.reshape(arr.shape[0], arr.shape[1] * len(filters))


def encoding_name(channel: str, filter_name: str) -> str:
    """The name of one encoding, ``<channel>_<filter>`` (e.g. ``Epoc.gyro_y_identity``)."""
    return f"{channel}_{filter_name}"


def encoding_names(channels: Sequence[str], filters: Sequence[str] = FILTER_NAMES) -> list[str]:
    """Names of all encodings in `filter_bank` column order (channel-major).

    Examples
    --------
    >>> encoding_names(["a", "b"], ["identity", "sobel"])
    ['a_identity', 'a_sobel', 'b_identity', 'b_sobel']
    """
    return [encoding_name(c, f) for c in channels for f in filters]


def split_encoding_name(name: str) -> tuple[str, str]:
    """Split ``<channel>_<filter>`` into (channel, filter); channels may contain '_'.

    Examples
    --------
    >>> split_encoding_name("Epoc.gyro_y_gabor1")
    ('Epoc.gyro_y', 'gabor1')
    """
    channel, sep, filter_name = name.rpartition("_")
    if not sep or not channel or filter_name not in FILTER_NAMES:
        raise ConfigError(
            f"Encoding name {name!r} is not of the form '<channel>_<filter>' with a filter "
            f"in {FILTER_NAMES}."
        )
    return channel, filter_name
