"""Figure of one simulated or recorded trial: key channels with its annotated events."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from cttm.data.segment import Annotations, Recording
from cttm.exceptions import DataError, OptionalDependencyError

__all__ = ["plot_trial"]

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
