"""Figures of cttm: firing maps (paper Fig. 7), NHNF over a raster (Fig. 5), F1(τ) curves
(Fig. 6) and a trial's key channels.

matplotlib is imported inside the functions, so importing cttm does not need it, and the
figures are built on `matplotlib.figure.Figure` objects rather than pyplot's global state
(they work headless with the Agg backend; save them with ``fig.savefig(path)``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cttm.data.segment import Annotations, Recording
from cttm.exceptions import ConfigError, DataError, OptionalDependencyError
from cttm.snn.raster import SpikeRaster

__all__ = [
    "PAPER_REFERENCE",
    "plot_f1_curves",
    "plot_firing_map",
    "plot_firing_maps_grid",
    "plot_nhnf_over_raster",
    "plot_paired_differences",
    "plot_polychronous_groups",
    "plot_trial",
    "strongest_groups",
    "trial_channels",
]

# The paper's CTTM F1(give) on its private surgical data (conference: τ 0.1 → 0.68,
# 0.5 → 0.87; journal version: 0.683, 0.852, 0.894 at τ 0.1, 0.5, 1.0).
PAPER_REFERENCE = {"conference": ((0.1, 0.68), (0.5, 0.87)),
                   "journal": ((0.1, 0.683), (0.5, 0.852), (1.0, 0.894))}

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


def _finish(fig: Any, out: str | Path | None) -> Any:
    """Lay the figure out, save it to `out` when given, and return it."""
    fig.tight_layout()
    if out is not None:
        fig.savefig(out, dpi=90)
    return fig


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


DEFAULT_TRIAL_CHANNELS = (
    "Epoc.gyro_y", "Kinect.face_yaw", "Myo.roll", "Myo.acceleration_y", "Kinect.lean_x",
    "Kinect.audioConfidence", "Myo.emg3", "Kinect.rightHand_x",
)


def trial_channels(recording: Recording, channels: Sequence[str] | None = None
                   ) -> tuple[str, ...]:
    """The channels `plot_trial` draws: `channels` checked against the recording, or a default.

    None picks the channels of `DEFAULT_TRIAL_CHANNELS` that the recording has, else its
    first 8 channels, so any dataset can be plotted.
    """
    names = tuple(recording.channel_names)
    if channels is None:
        chosen = tuple(c for c in DEFAULT_TRIAL_CHANNELS if c in names)
        return chosen or names[:8]
    chosen = tuple(channels)
    if not chosen:
        raise ConfigError("Name at least one channel to plot.")
    missing = [c for c in chosen if c not in names]
    if missing:
        shown = ", ".join(names[:12]) + (", …" if len(names) > 12 else "")
        raise DataError(f"{recording.name} has no channel(s) {missing}; its channels are "
                        f"{shown}.")
    return chosen


def plot_trial(
    recording: Recording,
    annotations: Annotations,
    *,
    channels: Sequence[str] | None = None,
    window_s: tuple[float, float] | None = (0.0, 30.0),
    out: str | Path | None = None,
):
    """Plot `channels` of one trial with give (red) and keep (blue) events shaded.

    `channels` None: the channels of `DEFAULT_TRIAL_CHANNELS` the recording has (the
    simulator's cue channels), or its first 8 channels when it has none of them.
    `window_s` (start, stop) in recording seconds; start must be before stop.
    Returns the matplotlib Figure; saves it as PNG when `out` is given.
    """
    channels = trial_channels(recording, channels)
    if window_s is not None and not float(window_s[0]) < float(window_s[1]):
        raise ConfigError(f"The plot window must start before it stops. Got start "
                          f"{window_s[0]} s, stop {window_s[1]} s.")
    t = recording.times_s
    mask = np.ones(t.size, dtype=bool)
    if window_s is not None:
        mask = (t >= window_s[0]) & (t <= window_s[1])
    if not mask.any():
        raise DataError(f"{recording.name} has no samples in {window_s[0]}–{window_s[1]} s; "
                        f"it runs from {t[0]:.2f} to {t[-1]:.2f} s.")
    _, Figure = _matplotlib()
    fig = Figure(figsize=(10, 1.3 * len(channels) + 0.6))
    axes = fig.subplots(len(channels), 1, sharex=True)
    axes = np.atleast_1d(axes)
    for ax, name in zip(axes, channels, strict=True):
        ax.plot(t[mask], recording.signals[mask, recording.channel_names.index(name)],
                lw=0.9, color="k")
        ax.set_ylabel(name.replace(".", ".\n", 1), rotation=0, ha="right", va="center",
                      fontsize=8)
        for onset, duration, label in zip(annotations.onset_s, annotations.duration_s,
                                          annotations.label, strict=True):
            if window_s is not None and (onset > window_s[1] or onset + duration < window_s[0]):
                continue
            ax.axvspan(onset, onset + duration, color="tab:red" if label == "give" else
                       "tab:blue", alpha=0.15 if label == "give" else 0.07, lw=0)
        ax.tick_params(labelsize=7)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(
        f"{recording.name}: give events red, keep events blue", fontsize=9
    )
    fig.tight_layout()
    if out is not None:
        fig.savefig(out, dpi=80)
    return fig


_METHOD_STYLE = {"cttm": ("tab:red", "o"), "dtw": ("tab:blue", "s"), "ishii": ("tab:green", "^"),
                 "snn-png": ("tab:purple", "D"), "prefix-lr": ("tab:gray", "v"),
                 "cttm-plus": ("tab:orange", "P"), "snn-strings": ("tab:pink", "X"),
                 "cttm-joint": ("gold", "d")}
_METHOD_STYLE["human"] = ("tab:brown", "h")  # an observer study's row (cttm.study)
# The field's anchors (cttm.anchors) in dark shades, so they read as references.
_METHOD_STYLE.update({"minirocket": ("tab:olive", "*"), "teaser": ("tab:cyan", "<"),
                      "nonmyopic": ("black", ">")})


def plot_f1_curves(
    results: dict,
    *,
    metrics: Sequence[str] = ("f1_give",),
    paper_reference: bool = True,
    out: str | Path | None = None,
):
    """F1(τ) (and other per-τ metrics) of every method in a results.json object.

    The paper's reference points are drawn as hollow black markers labelled "paper, private
    data": they come from other recordings and are a guide, not a target. Where the results
    carry bootstrap intervals (``ci``), each curve has its 95 % band; otherwise CTTM's
    F1(give) has the fold mean ± sd band.
    """
    _, Figure = _matplotlib()
    taus = np.asarray(results["taus"])
    names = {"f1_give": "F1 (turn-giving)", "macro_f1": "macro-F1",
             "balanced_accuracy": "balanced accuracy"}
    fig = Figure(figsize=(5.2 * len(metrics), 4))
    axes = fig.subplots(1, len(metrics), squeeze=False)
    for ax, metric in zip(axes[0], metrics, strict=True):
        for method, block in results["methods"].items():
            color, marker = _METHOD_STYLE.get(method, ("tab:orange", "x"))
            # A row may have its own τ grid (an observer study's) and gaps (None: no
            # answers at that τ yet), drawn as breaks in its line.
            x = np.asarray(block.get("taus", taus), dtype=float)
            values = np.asarray([np.nan if v is None else v for v in block[metric]],
                                dtype=float)
            ax.plot(x, values, marker=marker, color=color, label=block.get("label", method),
                    lw=1.6, ms=5, ls="--" if method == "human" else "-")
            ci = block.get("ci", {}).get(metric)
            if ci is not None:
                band = np.asarray([[np.nan, np.nan] if c is None else c for c in ci],
                                  dtype=float)
                ax.fill_between(x, band[:, 0], band[:, 1], color=color, alpha=0.15, lw=0)
            elif metric == "f1_give" and "f1_give_fold_sd" in block and method == "cttm":
                mean = np.asarray(block["f1_give_fold_mean"])
                sd = np.asarray(block["f1_give_fold_sd"])
                ax.fill_between(taus, mean - sd, mean + sd, color=color, alpha=0.12, lw=0,
                                label="cttm fold mean ± sd")
        if metric == "f1_give":
            floor = next(iter(results["methods"].values())).get("all_give_f1")
            if floor is not None:
                ax.axhline(floor, color="k", ls=":", lw=1, label=f"all-give floor ({floor:.2f})")
            if paper_reference:
                pts = np.array(PAPER_REFERENCE["journal"])
                ax.plot(pts[:, 0], pts[:, 1], ls="none", marker="*", ms=11, mfc="none",
                        color="k", label="paper, private data")
        ax.set_xlabel("observed fraction τ")
        ax.set_ylabel(names.get(metric, metric))
        ax.set_xlim(0.05, 1.02)
        ax.set_ylim(0, 1.0)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="lower right")
    protocol = results["dataset"].get("protocol", "leave-one-group-out")
    protocol = "leave-one-subject-out" if protocol == "leave-one-group-out" else protocol
    fig.suptitle(f"{results['dataset'].get('name', 'dataset')}: {protocol}", fontsize=10)
    return _finish(fig, out)


def plot_paired_differences(pairs: dict, *, metric: str = "macro_f1",
                            title: str | None = None, out: str | Path | None = None):
    """Paired differences (method − reference) of `metric` per τ with their 95 % intervals.

    `pairs` is what `cttm.evaluation.results.pair_many` returns (``cttm compare --out``);
    a line at 0 is "no difference", each method's band its paired interval.
    """
    _, Figure = _matplotlib()
    taus = np.asarray(pairs["taus"], dtype=float)
    fig = Figure(figsize=(6.4, 4))
    ax = fig.subplots()
    for method, block in pairs["differences"].items():
        color, marker = _METHOD_STYLE.get(method, ("tab:orange", "x"))
        diff = np.asarray(block[metric]["diff"], dtype=float)
        ci = np.asarray(block[metric]["ci"], dtype=float)
        ax.plot(taus, diff, marker=marker, color=color, lw=1.6, ms=5, label=method)
        ax.fill_between(taus, ci[:, 0], ci[:, 1], color=color, alpha=0.15, lw=0)
    ax.axhline(0.0, color="k", lw=1)
    ax.set_xlabel("observed fraction τ")
    ax.set_ylabel(f"{metric}: method − {pairs['reference']} (paired 95 % CI)")
    ax.set_xlim(0.05, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    if title:
        ax.set_title(title, fontsize=10)
    return _finish(fig, out)


def plot_nhnf_over_raster(
    spikes: np.ndarray,
    duration_ms: int,
    *,
    n_neurons: int = 250,
    n_bins: int = 50,
    title: str = "",
    out: str | Path | None = None,
):
    """One response's firing map with its NHNF histogram beside it (paper Fig. 5).

    Parameters
    ----------
    spikes : ndarray of shape (K, 2)
        (t_ms, neuron) of the response.
    """
    from cttm.descriptors.nhnf import bin_edges, nhnf

    _, Figure = _matplotlib()
    spikes = np.asarray(spikes).reshape(-1, 2)
    h = nhnf(np.column_stack([np.zeros(len(spikes), int), spikes]), np.array([duration_ms]),
             n_neurons=n_neurons, n_bins=n_bins)[0]
    edges = bin_edges(n_neurons, n_bins)
    fig = Figure(figsize=(9, 4.2))
    ax, axh = fig.subplots(1, 2, sharey=True, gridspec_kw={"width_ratios": [3, 1]})
    ax.scatter(spikes[:, 0], spikes[:, 1], s=3, color="tab:blue")
    for e in edges:
        ax.axhline(e - 0.5, color="tab:red", ls=":", lw=0.5)
    ax.set_xlim(0, duration_ms)
    ax.set_ylim(-0.5, n_neurons - 0.5)
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("neuron")
    ax.set_title(title or "firing map G", fontsize=9)
    axh.barh(edges[:-1] + np.diff(edges) / 2 - 0.5, h, height=np.diff(edges) * 0.9,
             color="tab:green")
    axh.set_xlabel("NHNF h_b (firings / ms)")
    axh.set_title(f"NHNF, B = {n_bins}", fontsize=9)
    return _finish(fig, out)


def strongest_groups(groups: Any, n: int) -> np.ndarray:
    """Indices of the `n` strongest groups: longest path, then most firings, then index;
    a group firing the same neurons as one already chosen (the same cascade reached from
    other anchors) is skipped."""
    order = np.lexsort((np.arange(len(groups)), -groups.sizes, -groups.longest_path))
    chosen: list[int] = []
    seen: set[frozenset[int]] = set()
    for g in order.tolist():
        key = frozenset(groups.firings(g)[:, 1].tolist())
        if key not in seen:
            seen.add(key)
            chosen.append(g)
        if len(chosen) == n:
            break
    return np.array(chosen, dtype=np.int64)


def plot_polychronous_groups(
    groups: Any,
    *,
    n_groups: int = 4,
    responses: Sequence[tuple[str, np.ndarray, int, np.ndarray]] = (),
    title: str = "",
    out: str | Path | None = None,
):
    """A network's strongest polychronous groups and the groups responses activate.

    Top row: the `n_groups` strongest groups (`strongest_groups`), each drawn as
    Izhikevich (2006) draws them: a dot per firing (anchors larger), a line per synaptic
    link from the pre-synaptic firing to the firing it helped cause. Bottom row, one panel
    per response: its firing map in grey and, in colour, the firings of every group it
    activates, placed at the activation's offset.

    Parameters
    ----------
    groups : PolychronousGroups
    responses : sequence of (label, spikes (K, 2) as (t_ms, neuron), duration_ms,
        activations (A, 2) as (offset_ms, group))
    """
    _, Figure = _matplotlib()
    chosen = strongest_groups(groups, n_groups)
    n_top = max(len(chosen), 1)
    n_bottom = len(responses)
    n_cols = max(n_top, 2) * max(n_bottom, 1)  # both rows split the same width evenly
    fig = Figure(figsize=(3.0 * max(n_top, 2), 3.0 + (3.2 if n_bottom else 0.0)))
    grid = fig.add_gridspec(2 if n_bottom else 1, n_cols)
    top_w = n_cols // n_top
    bottom_w = n_cols // max(n_bottom, 1)
    for k, g in enumerate(chosen):
        ax = fig.add_subplot(grid[0, k * top_w:(k + 1) * top_w])
        fir = groups.firings(int(g))
        anchors = set(groups.anchors[g].tolist())
        for pre, t_pre, post, t_post in groups.group_links(int(g)).tolist():
            ax.plot([t_pre, t_post], [pre, post], color="0.6", lw=0.6, zorder=1)
        is_anchor = np.array([n in anchors for n in fir[:, 1]])
        ax.scatter(fir[~is_anchor, 0], fir[~is_anchor, 1], s=10, color=_EXC_COLOR, zorder=2)
        ax.scatter(fir[is_anchor, 0], fir[is_anchor, 1], s=28, color="tab:orange", zorder=3,
                   label="anchors")
        ax.set_title(f"group {int(g)}: {fir.shape[0]} firings, path "
                     f"{int(groups.longest_path[g])}", fontsize=8)
        ax.set_xlabel("time (ms)", fontsize=8)
        if k == 0:
            ax.set_ylabel("neuron", fontsize=8)
            ax.legend(fontsize=7, loc="upper left")
        ax.tick_params(labelsize=7)
    if not len(chosen):
        ax = fig.add_subplot(grid[0, :])
        ax.text(0.5, 0.5, "no polychronous group", ha="center", va="center")
        ax.set_axis_off()
    colors = ["tab:red", "tab:green", "tab:purple", "tab:brown", "tab:cyan", "tab:olive"]
    for k, (label, spikes, duration, acts) in enumerate(responses):
        ax = fig.add_subplot(grid[1, k * bottom_w:(k + 1) * bottom_w])
        spikes = np.asarray(spikes).reshape(-1, 2)
        ax.scatter(spikes[:, 0], spikes[:, 1], s=3, color="0.75", zorder=1)
        acts = np.asarray(acts).reshape(-1, 2)
        for a, (offset, g) in enumerate(acts.tolist()):
            fir = groups.firings(int(g))
            ax.scatter(fir[:, 0] + offset, fir[:, 1], s=9, color=colors[a % len(colors)],
                       zorder=2)
        ax.set_xlim(0, duration)
        ax.set_ylim(-0.5, groups.n_neurons - 0.5)
        shown = ", ".join(str(g) for g in acts[:8, 1].tolist())
        more = "…" if acts.shape[0] > 8 else ""
        ax.set_title(f"{label}: {acts.shape[0]} activations\n(groups {shown}{more})",
                     fontsize=8)
        ax.set_xlabel("time (ms)", fontsize=8)
        ax.set_ylabel("neuron", fontsize=8)
        ax.tick_params(labelsize=7)
    if title:
        fig.suptitle(title, fontsize=9)
    return _finish(fig, out)
