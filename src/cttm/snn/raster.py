"""Spike rasters: compact spike lists, convertible to the paper's firing map G (§IV-C.2).

A response is stored as a spike list, not as the (N, T) boolean map G, because G is
mostly zeros (a few hundred spikes in 250 × 250 cells). `SpikeRaster` holds one response,
`RasterBatch` many (one per event, or per event × τ-prefix); both give counts per neuron
and firing rates h = count / T, the input of the NHNF descriptor (§IV-C.3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cttm._types import BoolArray, FloatArray, IntArray
from cttm.exceptions import DataError

__all__ = ["SpikeRaster", "RasterBatch"]


def _int_table(value: object, columns: int, name: str) -> IntArray:
    arr = np.asarray(value)
    if arr.size == 0:
        arr = arr.reshape(0, columns)
    if arr.ndim != 2 or arr.shape[1] != columns or (arr.size and arr.dtype.kind not in "iu"):
        raise DataError(
            f"{name} must be an int array of shape (K, {columns}). "
            f"Got shape {arr.shape}, dtype {arr.dtype}."
        )
    arr = np.array(arr, dtype=np.int64, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, kw_only=True, eq=False)
class SpikeRaster:
    """The spikes of one response of one network.

    Parameters
    ----------
    spikes : ndarray of shape (K, 2), int
        (t_ms, neuron) of every spike, t in [0, duration_ms).
    n_neurons : int
        N, the number of rows of the firing map.
    duration_ms : int
        T, the number of columns of the firing map.

    Examples
    --------
    >>> r = SpikeRaster(spikes=np.array([[3, 0], [7, 2]]), n_neurons=3, duration_ms=10)
    >>> r.to_firing_map().shape, r.counts().tolist()
    ((3, 10), [1, 0, 1])
    """

    spikes: IntArray
    n_neurons: int
    duration_ms: int

    def __post_init__(self) -> None:
        spikes = _int_table(self.spikes, 2, "spikes")
        object.__setattr__(self, "spikes", spikes)
        if spikes.size and (
            spikes[:, 0].min() < 0
            or spikes[:, 0].max() >= self.duration_ms
            or spikes[:, 1].min() < 0
            or spikes[:, 1].max() >= self.n_neurons
        ):
            raise DataError(
                f"spikes must have t in [0, {self.duration_ms}) and neuron in "
                f"[0, {self.n_neurons}). Got t in [{spikes[:, 0].min()}, {spikes[:, 0].max()}], "
                f"neuron in [{spikes[:, 1].min()}, {spikes[:, 1].max()}]."
            )

    @property
    def n_spikes(self) -> int:
        """K, the number of spikes."""
        return int(self.spikes.shape[0])

    def to_firing_map(self) -> BoolArray:
        """The firing map G ∈ {0, 1}^{N×T} of §IV-C.2.

        Returns
        -------
        ndarray of shape (N, T), bool
            G[n, t] is True when neuron n fired at ms t.
        """
        g = np.zeros((self.n_neurons, self.duration_ms), dtype=bool)
        g[self.spikes[:, 1], self.spikes[:, 0]] = True
        return g

    def counts(self) -> IntArray:
        """Number of spikes of each neuron, ndarray of shape (N,)."""
        return np.bincount(self.spikes[:, 1], minlength=self.n_neurons).astype(np.int64)

    def firing_rates(self) -> FloatArray:
        """Spikes per ms of each neuron, count / T — the NHNF input (§IV-C.3).

        Returns
        -------
        ndarray of shape (N,), float64
        """
        return self.counts() / float(self.duration_ms)


@dataclass(frozen=True, kw_only=True, eq=False)
class RasterBatch:
    """The spikes of R responses of one network, as one compact list.

    Parameters
    ----------
    spikes : ndarray of shape (K, 3), int
        (response, t_ms, neuron), sorted by response.
    durations_ms : ndarray of shape (R,), int
        T of each response.
    n_neurons : int
    event_index, prefix_index : ndarray of shape (R,), int, optional
        For prefix runs: the event and the prefix (position in the given τ list) of each
        response. Default: response r is event r, prefix 0.
    """

    spikes: IntArray
    durations_ms: IntArray
    n_neurons: int
    event_index: IntArray | None = None
    prefix_index: IntArray | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        spikes = _int_table(self.spikes, 3, "spikes")
        durations = np.array(self.durations_ms, dtype=np.int64, copy=True).ravel()
        n_resp = durations.shape[0]
        if spikes.size and np.any(np.diff(spikes[:, 0]) < 0):
            spikes = spikes[np.argsort(spikes[:, 0], kind="stable")]
        if spikes.size and (spikes[0, 0] < 0 or spikes[-1, 0] >= n_resp):
            raise DataError(
                f"spikes refer to responses outside [0, {n_resp}). "
                f"Got [{spikes[0, 0]}, {spikes[-1, 0]}]."
            )
        if spikes.size and (spikes[:, 2].min() < 0 or spikes[:, 2].max() >= self.n_neurons):
            raise DataError(f"spikes must have neuron indices in [0, {self.n_neurons}).")
        if spikes.size and np.any(spikes[:, 1] >= durations[spikes[:, 0]]):
            raise DataError("spikes must have t_ms below the duration of their response.")
        durations.setflags(write=False)
        spikes.setflags(write=False)
        set_(self, "spikes", spikes)
        set_(self, "durations_ms", durations)
        for name, default in (("event_index", np.arange(n_resp)), ("prefix_index", None)):
            value = getattr(self, name)
            if value is None:
                value = default if default is not None else np.zeros(n_resp, dtype=np.int64)
            value = np.array(value, dtype=np.int64, copy=True).ravel()
            if value.shape != (n_resp,):
                raise DataError(f"{name} must have one entry per response ({n_resp}).")
            value.setflags(write=False)
            set_(self, name, value)
        ptr = np.searchsorted(spikes[:, 0], np.arange(n_resp + 1), side="left")
        set_(self, "_ptr", ptr)

    def __len__(self) -> int:
        return int(self.durations_ms.shape[0])

    def __getitem__(self, r: int) -> SpikeRaster:
        """The response r as a `SpikeRaster` (spikes (K_r, 2) (t_ms, neuron))."""
        n = len(self)
        if not -n <= r < n:
            raise IndexError(f"response {r} out of range for a batch of {n}.")
        r = r % n
        ptr = self._ptr  # type: ignore[attr-defined]
        part = self.spikes[ptr[r] : ptr[r + 1], 1:]
        return SpikeRaster(
            spikes=part, n_neurons=self.n_neurons, duration_ms=int(self.durations_ms[r])
        )

    def spikes_of(self, r: int) -> IntArray:
        """Spike list (K_r, 2) (t_ms, neuron) of response r, without building a raster."""
        ptr = self._ptr  # type: ignore[attr-defined]
        return self.spikes[ptr[r] : ptr[r + 1], 1:]

    def counts(self) -> IntArray:
        """Spikes per response and neuron, ndarray of shape (R, N), int64."""
        flat = self.spikes[:, 0] * self.n_neurons + self.spikes[:, 2]
        counts = np.bincount(flat, minlength=len(self) * self.n_neurons)
        return counts.reshape(len(self), self.n_neurons).astype(np.int64)

    def firing_rates(self) -> FloatArray:
        """count / T per response and neuron, ndarray of shape (R, N) — the NHNF input."""
        return self.counts() / self.durations_ms[:, None].astype(np.float64)
