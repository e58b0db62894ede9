"""Figures of cttm: firing maps (rasters) of network responses, as in the paper's Fig. 7.

matplotlib is imported inside the functions, so importing cttm does not need it, and the
figures are built on `matplotlib.figure.Figure` objects rather than pyplot's global state
(they work headless with the Agg backend; save them with ``fig.savefig(path)``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from cttm.exceptions import DataError, OptionalDependencyError
from cttm.snn.raster import SpikeRaster

__all__ = ["plot_firing_map", "plot_firing_maps_grid"]

_EXC_COLOR = "tab:blue"
_INH_COLOR = "tab:red"


def _matplotlib() -> Any:
    try:
        import matplotlib
        from matplotlib.figure import Figure
    except ImportError:  # pragma: no cover - matplotlib is a dependency
        raise OptionalDependencyError(
            "Plotting needs matplotlib: pip install matplotlib"
        ) from None
    return matplotlib, Figure


def _as_raster(
    raster_or_spikes: Any, n_neurons: int | None, duration_ms: int | None
) -> SpikeRaster:
    if isinstance(raster_or_spikes, SpikeRaster):
        return raster_or_spikes
    arr = np.asarray(raster_or_spikes)
    if arr.dtype == bool and arr.ndim == 2:  # a firing map G of shape (N, T)
        neuron, t = np.nonzero(arr)
        return SpikeRaster(spikes=np.column_stack([t, neuron]), n_neurons=arr.shape[0],
                           duration_ms=arr.shape[1])
    if (arr.ndim == 2 and arr.shape[1] == 2) or arr.size == 0:
        arr = arr.reshape(-1, 2).astype(np.int64)
        if n_neurons is None:
            n_neurons = int(arr[:, 1].max()) + 1 if arr.size else 1
        if duration_ms is None:
            duration_ms = int(arr[:, 0].max()) + 1 if arr.size else 1
        return SpikeRaster(spikes=arr, n_neurons=n_neurons, duration_ms=duration_ms)
    raise DataError(
        "plot_firing_map needs a SpikeRaster, a spike list of shape (K, 2) (t_ms, neuron) "
        f"or a boolean firing map of shape (N, T). Got an array of shape {arr.shape}."
    )


def plot_firing_map(
    raster_or_spikes: Any,
    ax: Any = None,
    *,
    n_neurons: int | None = None,
    duration_ms: int | None = None,
    n_excitatory: int | None = 200,
    input_end_ms: float | None = None,
    title: str | None = None,
    marker_size: float = 2.0,
) -> Any:
    """Plot one response as a raster: a dot at (t, neuron) for every spike (§IV-C.2).

    Parameters
    ----------
    raster_or_spikes : SpikeRaster, ndarray of shape (K, 2), or bool ndarray of shape (N, T)
        The response: a raster, a spike list (t_ms, neuron), or the firing map G.
    ax : matplotlib Axes, optional
        Where to draw; a new figure with one axes is made when omitted.
    n_neurons, duration_ms : int, optional
        Size of the map when a bare spike list is given (default: from the spikes).
    n_excitatory : int or None
        Neurons below this index are drawn as excitatory (blue), the rest inhibitory
        (red), with a line between; None draws all alike.
    input_end_ms : float, optional
        Draw a dashed line where the input ends (5·n ms), the start of the silent tail.
    title : str, optional
    marker_size : float

    Returns
    -------
    matplotlib Axes
    """
    _, Figure = _matplotlib()
    raster = _as_raster(raster_or_spikes, n_neurons, duration_ms)
    if ax is None:
        ax = Figure(figsize=(5, 4)).add_subplot()
    t, neuron = raster.spikes[:, 0], raster.spikes[:, 1]
    if n_excitatory is None:
        ax.scatter(t, neuron, s=marker_size, c="black", marker=".", linewidths=0)
    else:
        exc = neuron < n_excitatory
        ax.scatter(t[exc], neuron[exc], s=marker_size, c=_EXC_COLOR, marker=".",
                   linewidths=0, label="excitatory")
        ax.scatter(t[~exc], neuron[~exc], s=marker_size, c=_INH_COLOR, marker=".",
                   linewidths=0, label="inhibitory")
        if 0 < n_excitatory < raster.n_neurons:
            ax.axhline(n_excitatory - 0.5, color="0.6", linewidth=0.5)
    if input_end_ms is not None:
        ax.axvline(input_end_ms, color="0.3", linestyle="--", linewidth=0.8)
    ax.set_xlim(0, raster.duration_ms)
    ax.set_ylim(-0.5, raster.n_neurons - 0.5)
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("neuron")
    if title is not None:
        ax.set_title(title)
    return ax


def plot_firing_maps_grid(
    keep: Sequence[Any],
    give: Sequence[Any],
    *,
    n_per_class: int = 6,
    n_excitatory: int | None = 200,
    input_end_ms: Sequence[float | None] | None = None,
    suptitle: str | None = "Firing maps: turn-keeping (top) and turn-giving (bottom)",
    figsize: tuple[float, float] | None = None,
) -> Any:
    """Responses of one network to turn-keeping and turn-giving events (paper Fig. 7).

    Parameters
    ----------
    keep, give : sequence of SpikeRaster (or anything `plot_firing_map` takes)
        Responses to keep (y = 0) and give (y = 1) events; the first ``n_per_class`` of
        each are drawn, keep in the top row and give in the bottom row.
    n_per_class : int
        Columns of the grid (the paper shows 6 of each).
    input_end_ms : sequence of float or None, optional
        Per panel (keep panels first, then give), where the input ends.
    suptitle : str, optional
    figsize : (float, float), optional

    Returns
    -------
    matplotlib Figure
    """
    _, Figure = _matplotlib()
    keep, give = list(keep)[:n_per_class], list(give)[:n_per_class]
    if not keep and not give:
        raise DataError("plot_firing_maps_grid needs at least one keep or give response.")
    cols = max(len(keep), len(give))
    fig = Figure(figsize=figsize or (2.4 * cols, 5.2), layout="constrained")
    axes = fig.subplots(2, cols, squeeze=False, sharey=True)
    ends = list(input_end_ms) if input_end_ms is not None else []
    for row, (label, responses) in enumerate((("keep", keep), ("give", give))):
        for col in range(cols):
            ax = axes[row, col]
            if col >= len(responses):
                ax.set_axis_off()
                continue
            k = row * len(keep) + col
            plot_firing_map(
                responses[col], ax, n_excitatory=n_excitatory,
                input_end_ms=ends[k] if k < len(ends) else None,
                title=f"{label} {col + 1}", marker_size=1.5,
            )
            if col:
                ax.set_ylabel("")
            if row == 0:
                ax.set_xlabel("")
    if suptitle:
        fig.suptitle(suptitle)
    return fig
