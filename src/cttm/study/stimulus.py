"""What an observer sees of a clip: the recording up to its pause point, made visible.

A clip is event k cut at its pause point τ: the first n_τ = max(1, ⌈τ·L_k⌉) samples
(`cttm._prefix`), the same prefix every method sees. Nothing after the cut is written into
a clip's stimulus, so for the figure and the traces nothing after it can reach the browser;
a video file is served whole and the page stops it at the pause point.

Three kinds of stimulus (docs/study.md):

- ``video``: the trial has a video named in the dataset manifest (``video`` and
  ``video_offset_s`` in its ``[[trials]]`` entry; recording time = video time + offset).
  The page plays the video from the event's start to its pause point.
- ``figure``: the recording has the simulator's body channels (`FIGURE_ROLES`): a moving
  figure is drawn from its head, trunk, hand and forearm channels, with the speech cue as
  text, beside the traces of the chosen channels.
- ``traces``: any other recording: the chosen channels drawn as they unfold.

Traces are scaled per channel by the 1st and 99th percentiles of that channel over every
event of the dataset, so one scale holds for all clips and a clip's own extent does not
rescale (and so reveal) anything; the time axis spans the longest event of the dataset,
so the length of an event (which may differ between classes) is not shown either.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cttm._prefix import prefix_length
from cttm.data.events import EventSet
from cttm.exceptions import ConfigError, DatasetFormatError

__all__ = ["FIGURE_ROLES", "FIGURE_TRACES", "SPEECH_THRESHOLD", "build_stimulus",
           "channel_scales", "choose_channels", "manifest_videos", "stimulus_mode"]

# The body channels of the simulator (cttm.data.synthetic, the paper's Kinect, Myo and
# Epoc set-up) the figure is drawn from: role -> channel.
FIGURE_ROLES = {
    "head_yaw_deg": "Kinect.face_yaw",
    "head_pitch_deg": "Kinect.face_pitch",
    "lean_x": "Kinect.lean_x",
    "lean_y": "Kinect.lean_y",
    "left_hand_x_m": "Kinect.leftHand_x",
    "left_hand_y_m": "Kinect.leftHand_y",
    "right_hand_x_m": "Kinect.rightHand_x",
    "right_hand_y_m": "Kinect.rightHand_y",
    "forearm_roll_rad": "Myo.roll",
    "speech": "Kinect.audioConfidence",
}
# Traces shown beside the figure: what a video of the scene would show (head turn, arm,
# lean, speech) and one operating channel (EMG), so that operating is visible as well.
FIGURE_TRACES = ("Kinect.face_yaw", "Myo.roll", "Kinect.lean_x", "Kinect.audioConfidence",
                 "Myo.emg0")
# Speech-detector confidence above which the figure's speech cue reads "speaking": the
# simulator's speech raises Kinect.audioConfidence by about 0.8 over a baseline near 0.
SPEECH_THRESHOLD = 0.4
# Traces of another recording when none are chosen: the first channels, at most this many.
DEFAULT_TRACE_COUNT = 6
# Decimals kept in a stimulus: far below what a drawn trace or figure can show.
_DECIMALS = 4


def stimulus_mode(channel_names: Sequence[str], has_video: bool) -> str:
    """``video`` where the trial has one, ``figure`` for the simulator's channels, else
    ``traces``."""
    if has_video:
        return "video"
    if all(c in channel_names for c in FIGURE_ROLES.values()):
        return "figure"
    return "traces"


def choose_channels(channel_names: Sequence[str], chosen: Sequence[str] | None) -> list[str]:
    """The trace channels: `chosen` (each checked), else the figure's or the first few."""
    names = list(channel_names)
    if chosen:
        unknown = [c for c in chosen if c not in names]
        if unknown:
            raise ConfigError(f"Channel(s) {unknown} are not in the dataset; it has "
                              f"{', '.join(names[:12])}{', …' if len(names) > 12 else ''}.")
        if len(set(chosen)) != len(chosen):
            raise ConfigError(f"The channels to show list one twice: {list(chosen)}.")
        return list(chosen)
    if all(c in names for c in FIGURE_ROLES.values()):
        return list(FIGURE_TRACES)
    return names[:DEFAULT_TRACE_COUNT]


def channel_scales(events: EventSet, channels: Sequence[str]) -> dict[str, list[float]]:
    """Each channel's display range [1st, 99th percentile] over every event."""
    index = [events.channel_names.index(c) for c in channels]
    stacked = np.concatenate([x[:, index] for x in events.X], axis=0)
    low, high = np.nanpercentile(stacked, [1.0, 99.0], axis=0)
    scales = {}
    for c, lo, hi in zip(channels, low, high, strict=True):
        if not hi > lo:  # a constant channel: centre it
            lo, hi = lo - 1.0, hi + 1.0
        scales[c] = [float(lo), float(hi)]
    return scales


def manifest_videos(dataset_folder: str | Path) -> dict[tuple[str, str], dict[str, Any]]:
    """(subject, trial) -> {"path", "offset_s"} for the trials whose manifest entry names a
    video (``video = "PATH"``, relative to the dataset folder; ``video_offset_s``: recording
    time = video time + offset, default 0)."""
    from cttm.data.tables import read_toml

    root = Path(dataset_folder)
    meta_path = root / "dataset.toml"
    if not meta_path.is_file():
        return {}
    meta = read_toml(meta_path)
    found: dict[tuple[str, str], dict[str, Any]] = {}
    for i, entry in enumerate(meta.get("trials", []) or []):
        if not isinstance(entry, dict) or "video" not in entry:
            continue
        where = f"{meta_path} [[trials]] #{i + 1}"
        video = entry["video"]
        if not isinstance(video, str) or not video.strip():
            raise DatasetFormatError(f"{where}: 'video' must be a file name. Got {video!r}.")
        path = (root / video).resolve()
        if not path.is_file():
            raise DatasetFormatError(f"{where}: video {video!r} not found ({path}).")
        offset = entry.get("video_offset_s", 0.0)
        if isinstance(offset, bool) or not isinstance(offset, int | float) or \
                not math.isfinite(offset):
            raise DatasetFormatError(f"{where}: 'video_offset_s' must be a number of seconds "
                                     f"(recording time = video time + offset). Got {offset!r}.")
        found[str(entry.get("subject")), str(entry.get("trial"))] = {
            "path": str(path), "offset_s": float(offset)}
    return found


def _rounded(values: np.ndarray) -> list[list[float]]:
    return np.round(np.asarray(values, dtype=np.float64), _DECIMALS).tolist()


def build_stimulus(events: EventSet, k: int, tau: float, *, mode: str,
                   channels: Sequence[str], scales: Mapping[str, Sequence[float]],
                   axis_samples: int, video: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The stimulus of event `k` at pause point `tau`: only its first n_τ samples.

    Returns
    -------
    dict
        ``mode``, ``sample_rate_hz``, ``n_shown`` (samples up to the pause point),
        ``axis_samples`` (the time axis: the dataset's longest event), ``channels`` and
        ``traces`` (n_shown rows of the channels scaled to [0, 1] by `scales`); for
        ``figure`` the raw ``figure`` roles (role -> n_shown values) and the speech
        threshold; for ``video`` its ``start_s`` and ``stop_s`` on the video's clock.
    """
    x = events.X[k]
    n_shown = prefix_length(x.shape[0], tau)
    shown = x[:n_shown]
    names = events.channel_names
    cols = [names.index(c) for c in channels]
    lo = np.array([scales[c][0] for c in channels])
    hi = np.array([scales[c][1] for c in channels])
    traces = (shown[:, cols] - lo) / (hi - lo)
    out: dict[str, Any] = {
        "mode": mode, "sample_rate_hz": float(events.sample_rate_hz), "n_shown": int(n_shown),
        "axis_samples": int(axis_samples), "channels": list(channels),
        "traces": _rounded(np.clip(traces, -0.25, 1.25)),
    }
    if mode == "figure":
        out["figure"] = {role: _rounded(shown[:, names.index(c)])
                         for role, c in FIGURE_ROLES.items()}
        out["speech_threshold"] = SPEECH_THRESHOLD
    if mode == "video":
        if video is None:
            raise ConfigError("A video stimulus needs the trial's video.")
        start = float(events.onsets_s[k]) - float(video["offset_s"])
        out["start_s"] = round(start, 6)
        out["stop_s"] = round(start + n_shown / float(events.sample_rate_hz), 6)
    return out
