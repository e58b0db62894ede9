"""Figures of datasets and results: a trial's key channels, F1(τ) curves, NHNF over a raster.

matplotlib is imported lazily (Agg backend) so that importing cttm stays light.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from cttm.data.segment import Annotations, Recording
from cttm.exceptions import DataError, OptionalDependencyError

__all__ = ["PAPER_REFERENCE", "plot_f1_curves", "plot_firing_maps", "plot_nhnf_over_raster",
           "plot_trial"]

# The paper's CTTM F1(give) on its private surgical data (conference: τ 0.1 → 0.68,
# 0.5 → 0.87; journal version: 0.683, 0.852, 0.894 at τ 0.1, 0.5, 1.0).
PAPER_REFERENCE = {"conference": ((0.1, 0.68), (0.5, 0.87)),
                   "journal": ((0.1, 0.683), (0.5, 0.852), (1.0, 0.894))}

DEFAULT_TRIAL_CHANNELS = (
    "Epoc.gyro_y", "Kinect.face_yaw", "Myo.roll", "Myo.acceleration_y", "Kinect.lean_x",
    "Kinect.audioConfidence", "Myo.emg3", "Kinect.rightHand_x",
)


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt
    except ImportError:  # pragma: no cover - matplotlib is a core dependency
        raise OptionalDependencyError("Plotting needs matplotlib: pip install matplotlib") from None
    return plt


def plot_trial(
    recording: Recording,
    annotations: Annotations,
    *,
    channels: Sequence[str] = DEFAULT_TRIAL_CHANNELS,
    window_s: tuple[float, float] | None = (0.0, 30.0),
    out: str | Path | None = None,
):
    """Plot `channels` of one trial with give (red) and keep (blue) events shaded.

    Returns the matplotlib Figure; saves it as PNG when `out` is given.
    """
    plt = _pyplot()
    missing = [c for c in channels if c not in recording.channel_names]
    if missing:
        raise DataError(f"{recording.name} has no channel(s) {missing}.")
    t = recording.times_s
    mask = np.ones(t.size, dtype=bool)
    if window_s is not None:
        mask = (t >= window_s[0]) & (t <= window_s[1])
    fig, axes = plt.subplots(len(channels), 1, figsize=(10, 1.3 * len(channels) + 0.6),
                             sharex=True)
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
                 "snn-png": ("tab:purple", "D"), "prefix-lr": ("tab:gray", "v")}


def plot_f1_curves(
    results: dict,
    *,
    metrics: Sequence[str] = ("f1_give",),
    paper_reference: bool = True,
    out: str | Path | None = None,
):
    """F1(τ) (and other per-τ metrics) of every method in a results.json object.

    The paper's reference points are drawn as hollow black markers labelled "paper, private
    data": they come from other recordings and are a guide, not a target.
    """
    plt = _pyplot()
    taus = np.asarray(results["taus"])
    names = {"f1_give": "F1 (turn-giving)", "macro_f1": "macro-F1",
             "balanced_accuracy": "balanced accuracy"}
    fig, axes = plt.subplots(1, len(metrics), figsize=(5.2 * len(metrics), 4), squeeze=False)
    for ax, metric in zip(axes[0], metrics, strict=True):
        for method, block in results["methods"].items():
            color, marker = _METHOD_STYLE.get(method, ("tab:orange", "x"))
            values = np.asarray(block[metric])
            ax.plot(taus, values, marker=marker, color=color, label=method, lw=1.6, ms=5)
            if metric == "f1_give" and "f1_give_fold_sd" in block and method == "cttm":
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
    fig.suptitle(f"{results['dataset'].get('name', 'dataset')}: leave-one-subject-out",
                 fontsize=10)
    fig.tight_layout()
    if out is not None:
        fig.savefig(out, dpi=90)
    return fig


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

    plt = _pyplot()
    spikes = np.asarray(spikes).reshape(-1, 2)
    h = nhnf(np.column_stack([np.zeros(len(spikes), int), spikes]), np.array([duration_ms]),
             n_neurons=n_neurons, n_bins=n_bins)[0]
    edges = bin_edges(n_neurons, n_bins)
    fig, (ax, axh) = plt.subplots(1, 2, figsize=(9, 4.2), sharey=True,
                                  gridspec_kw={"width_ratios": [3, 1]})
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
    fig.tight_layout()
    if out is not None:
        fig.savefig(out, dpi=90)
    return fig


def plot_firing_maps(batch, labels: np.ndarray, *, title: str = "",
                     out: str | Path | None = None):
    """Firing maps of several responses, keep events on the top rows, give below (Fig. 7).

    Parameters
    ----------
    batch : RasterBatch
        One response per event (spikes (K, 3) (response, t_ms, neuron)).
    labels : ndarray of shape (R,)
        1 = give, 0 = keep, per response.
    """
    plt = _pyplot()
    labels = np.asarray(labels)
    order = list(np.flatnonzero(labels == 0)) + list(np.flatnonzero(labels == 1))
    n_cols = 6
    n_rows = max(1, int(np.ceil(len(order) / n_cols)))
    fig, axes = plt.subplots(n_rows, n_cols, figsize=(2.1 * n_cols, 1.9 * n_rows),
                             sharex=True, sharey=True, squeeze=False)
    t_max = int(np.max(batch.durations_ms)) if len(batch) else 250
    for ax in axes.ravel():
        ax.set_visible(False)
    for k, r in enumerate(order):
        ax = axes.ravel()[k]
        ax.set_visible(True)
        sp = batch.spikes_of(int(r))
        ax.scatter(sp[:, 0], sp[:, 1], s=1.2, color="tab:blue")
        ax.set_xlim(0, t_max)
        ax.set_ylim(0, batch.n_neurons)
        ax.set_title(f"{'give' if labels[r] == 1 else 'keep'}: {len(sp)} spikes", fontsize=7)
        ax.tick_params(labelsize=6)
    fig.supxlabel("time (ms)", fontsize=8)
    fig.supylabel("neuron", fontsize=8)
    fig.suptitle(title or "SNN responses: keep (top), give (bottom)", fontsize=9)
    fig.tight_layout()
    if out is not None:
        fig.savefig(out, dpi=90)
    return fig
