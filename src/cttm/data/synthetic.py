"""Surgical turn-taking simulator: continuous multimodal trials with known ground truth.

The paper's recordings are private, so this module generates data with their structure
(§III, §V-A, §V-B; docs/methods.md §1) for every part of the library to run and be tested on:

- 12 subjects × 5 trials, each trial a sequence of subtasks: one or two operating
  actions (turn-keeping events, 1–2 s each) → an instrument request (turn-giving event,
  1–2 s) → the nurse delivers (not annotated) → …, about 14 requests a trial, giving close
  to the paper's 846 give / 1305 keep events;
- the paper's 50 channels at 20 Hz (`cttm.data.channels.PAPER_CHANNELS`);
- give events carry the *implicit* cues first — a head turn toward the nurse (a pulse on
  `Epoc.gyro_y`, the angular velocity, and a held rotation of `Kinect.face_yaw`), an arm
  posture change (`Myo.roll` held, a movement pulse on `Myo.acceleration_y`), a lean
  toward the nurse (`Kinect.lean_x`) — then the *explicit* cue later in the event: speech
  (`Kinect.audioConfidence` rising). Operating stops gradually at the start of a request
  (a 0.4 s lag), so the first samples of a give event still look like operating;
- keep events carry operating signatures: EMG bursts, hand motion (Kinect hands − spine),
  Myo gyroscope and acceleration activity; and confounders at configurable rates:
  talking while operating (an audioConfidence bump) and glances toward the nurse (a small
  head-turn pulse);
- subjects differ: cue timing (a per-subject shift), cue amplitudes, which implicit cues
  they use, how often they speak when requesting, noise level, sensor offsets and drift;
  the EEG channels carry only motion artefacts of head turns and the EmoState channels a
  weak engagement bump, so they are realistic but weakly informative.

Every event's ground truth (the onset sample of each cue relative to the event start, −1
when absent) is kept in the annotation table's extra columns and so in
`EventSet.metadata`. The whole output is a function of (config, seed).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from cttm.config import MAX_EVENT_SAMPLES, cited
from cttm.data.channels import PAPER_CHANNELS, PAPER_UNITS
from cttm.data.events import EventSet
from cttm.data.segment import Annotations, Recording, SegmentReport, segment_many
from cttm.exceptions import ConfigError

__all__ = [
    "CUE_CHANNELS",
    "CUE_NAMES",
    "SimulatorConfig",
    "SubjectProfile",
    "SyntheticDataset",
    "simulate",
    "simulate_trial",
]

CUE_NAMES = ("head_turn", "arm", "lean", "speech")
# The channels each cue drives: what a feature selector should find.
CUE_CHANNELS = {
    "head_turn": ("Epoc.gyro_y", "Kinect.face_yaw"),
    "arm": ("Myo.roll", "Myo.acceleration_y"),
    "lean": ("Kinect.lean_x",),
    "speech": ("Kinect.audioConfidence",),
}
OPERATING_CHANNELS = (
    tuple(f"Myo.emg{i}" for i in range(8))
    + ("Myo.gyro_x", "Myo.gyro_y", "Myo.gyro_z")
    + ("Myo.acceleration_x", "Myo.acceleration_z")
    + ("Kinect.leftHand_x", "Kinect.leftHand_y", "Kinect.leftHand_z")
    + ("Kinect.rightHand_x", "Kinect.rightHand_y", "Kinect.rightHand_z")
)
_CH = {name: i for i, name in enumerate(PAPER_CHANNELS)}


@dataclass(frozen=True, kw_only=True)
class SimulatorConfig:
    """Parameters of the simulated surgical task; defaults reproduce the paper's counts."""

    n_subjects: int = cited(12, "§V-A: twelve participants")
    n_trials: int = cited(5, "§V-A: each participant repeated the task 5 times")
    requests_per_trial: int = cited(14, "§V-A: on average 14 instrument requests per trial")
    requests_spread: int = cited(2, "not in paper: requests per trial uniform in 14 ± 2")
    p_two_keeps: float = cited(
        0.54, "not in paper: 1 or 2 operating actions per request, giving 1305/846 keep/give"
    )
    event_duration_s: tuple[float, float] = cited((1.0, 2.0), "§IV-C.1: events under 2 s")
    delivery_duration_s: tuple[float, float] = cited(
        (1.0, 2.5), "not in paper: the nurse's delivery, not annotated"
    )
    lead_in_s: float = cited(1.0, "not in paper: rest before the first action")
    sample_rate_hz: float = cited(20.0, "§V-B: 20 Hz")
    difficulty: float = cited(
        1.0, "not in paper: scales noise and confounder rates (0.5 easy, 2 hard)"
    )
    p_talk_while_operating: float = cited(0.15, "not in paper: confounder rate")
    p_glance_while_operating: float = cited(0.15, "not in paper: confounder rate")
    p_cue_used: float = cited(0.75, "not in paper: chance a subject uses each implicit cue")
    speech_rate_range: tuple[float, float] = cited(
        (0.7, 1.0), "not in paper: per-subject share of requests with speech"
    )
    subject_timing_sd: float = cited(
        0.06, "not in paper: per-subject shift of cue onsets, in event fractions"
    )
    subject_amplitude_sd: float = cited(0.35, "not in paper: log-sd of per-subject cue gains")
    noise_range: tuple[float, float] = cited((0.7, 1.5), "not in paper: per-subject noise scale")
    offset_sd: float = cited(1.0, "not in paper: sensor offsets, in channel noise units")
    drift_sd: float = cited(1.5, "not in paper: drift over a trial, in channel noise units")
    operating_lag_s: float = cited(0.4, "not in paper: operating stops/starts with this lag")

    def __post_init__(self) -> None:
        for name in ("n_subjects", "n_trials", "requests_per_trial"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ConfigError(f"The '{name}' parameter must be an int >= 1. Got {value!r}.")
        if not 0 <= self.requests_spread < self.requests_per_trial:
            raise ConfigError(
                "The 'requests_spread' parameter must be in [0, requests_per_trial). "
                f"Got {self.requests_spread}."
            )
        for name in ("p_two_keeps", "p_talk_while_operating", "p_glance_while_operating",
                     "p_cue_used"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ConfigError(f"The '{name}' parameter must be in [0, 1]. Got {value!r}.")
        if not self.difficulty > 0:
            raise ConfigError(f"The 'difficulty' parameter must be > 0. Got {self.difficulty!r}.")
        lo, hi = self.event_duration_s
        if not 0 < lo <= hi:
            raise ConfigError(f"event_duration_s must satisfy 0 < low <= high. Got {(lo, hi)}.")


@dataclass(frozen=True, kw_only=True)
class SubjectProfile:
    """How one simulated subject behaves and how their sensors sit."""

    subject: str
    uses_cue: dict[str, bool]
    cue_gain: dict[str, float]
    timing_shift: float
    speech_rate: float
    noise_scale: float
    offsets: np.ndarray = field(repr=False)
    drift: np.ndarray = field(repr=False)
    gains: np.ndarray = field(repr=False)


@dataclass(frozen=True, eq=False)
class SyntheticDataset:
    """The simulator's output: recordings, their annotations and the subjects' profiles."""

    name: str
    recordings: tuple[Recording, ...]
    annotations: tuple[Annotations, ...]
    profiles: tuple[SubjectProfile, ...]
    config: SimulatorConfig
    seed: int
    units: tuple[str, ...] = PAPER_UNITS

    def segment(self, max_samples: int | None = MAX_EVENT_SAMPLES
                ) -> tuple[EventSet, SegmentReport]:
        return segment_many(list(zip(self.recordings, self.annotations, strict=True)),
                            max_samples=max_samples)

    @property
    def events(self) -> EventSet:
        """All turn events, segmented with the paper's 39-sample cap."""
        return self.segment()[0]


# Typical noise standard deviation of each channel family (in the channel's unit).
def _channel_noise_scale() -> np.ndarray:
    scale = np.ones(len(PAPER_CHANNELS))
    for name, i in _CH.items():
        if name.startswith("Myo.emg"):
            scale[i] = 1.0
        elif name in ("Myo.roll", "Myo.pitch", "Myo.yaw"):
            scale[i] = 0.05
        elif name.startswith("Myo.acceleration"):
            scale[i] = 0.05
        elif name.startswith("Myo.gyro"):
            scale[i] = 5.0
        elif name.startswith("Kinect.face"):
            scale[i] = 2.0
        elif "Hand" in name or name.startswith("Kinect.lean"):
            scale[i] = 0.02
        elif name == "Kinect.audioConfidence":
            scale[i] = 0.04
        elif name.startswith("Epoc.gyro"):
            scale[i] = 2.0
        elif name.split(".")[1] in ("engagement", "frustration", "meditation", "excitement",
                                    "valence"):
            scale[i] = 0.02
        else:  # EEG, µV
            scale[i] = 8.0
    return scale


_NOISE = _channel_noise_scale()


def _make_profile(subject: str, cfg: SimulatorConfig, rng: np.random.Generator) -> SubjectProfile:
    implicit = ("head_turn", "arm", "lean")
    uses = {c: bool(rng.random() < cfg.p_cue_used) for c in implicit}
    if not any(uses.values()):
        uses[implicit[int(rng.integers(len(implicit)))]] = True
    uses["speech"] = True
    gains = {c: float(np.exp(rng.normal(0.0, cfg.subject_amplitude_sd))) for c in CUE_NAMES}
    m = len(PAPER_CHANNELS)
    return SubjectProfile(
        subject=subject,
        uses_cue=uses,
        cue_gain=gains,
        timing_shift=float(rng.normal(0.0, cfg.subject_timing_sd)),
        speech_rate=float(rng.uniform(*cfg.speech_rate_range)),
        noise_scale=float(rng.uniform(*cfg.noise_range)) * cfg.difficulty,
        offsets=rng.normal(0.0, cfg.offset_sd, size=m) * _NOISE,
        drift=rng.normal(0.0, cfg.drift_sd, size=m) * _NOISE,
        gains=np.exp(rng.normal(0.0, 0.2, size=m)),
    )


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def _box(t: np.ndarray, start: float, stop: float, ramp_s: float) -> np.ndarray:
    """A smooth 0 → 1 → 0 window from `start` to `stop` seconds."""
    return _sigmoid((t - start) / ramp_s) - _sigmoid((t - stop) / ramp_s)


def _pulse(t: np.ndarray, centre: float, width_s: float) -> np.ndarray:
    return np.exp(-0.5 * ((t - centre) / width_s) ** 2)


def _ar1_noise(rng: np.random.Generator, shape: tuple[int, int], phi: float) -> np.ndarray:
    """Unit-variance AR(1) noise along axis 0: sensors' noise is coloured, not white."""
    white = rng.standard_normal(shape)
    out = np.empty(shape)
    out[0] = white[0]
    innovation = np.sqrt(1.0 - phi * phi)
    for i in range(1, shape[0]):
        out[i] = phi * out[i - 1] + innovation * white[i]
    return out


def _plan_trial(cfg: SimulatorConfig, rng: np.random.Generator) -> list[tuple[str, float, float]]:
    """The subtask sequence of one trial: (kind, start s, stop s), kinds keep/give/deliver.

    Boundaries fall on the sample grid, as an annotator's frame-accurate marks would after
    synchronisation, so that event lengths are exact sample counts.
    """
    rate = cfg.sample_rate_hz
    n_requests = cfg.requests_per_trial + int(
        rng.integers(-cfg.requests_spread, cfg.requests_spread + 1)
    )

    def draw(bounds: tuple[float, float]) -> int:
        lo, hi = (round(b * rate) for b in bounds)
        return int(rng.integers(max(1, lo), max(lo, hi - 1) + 1))

    i = round(cfg.lead_in_s * rate)
    plan = []
    for _ in range(n_requests):
        n_keep = 2 if rng.random() < cfg.p_two_keeps else 1
        for _ in range(n_keep):
            d = draw(cfg.event_duration_s)
            plan.append(("keep", i / rate, (i + d) / rate))
            i += d
        d = draw(cfg.event_duration_s)
        plan.append(("give", i / rate, (i + d) / rate))
        i += d
        d = draw(cfg.delivery_duration_s)
        plan.append(("deliver", i / rate, (i + d) / rate))
        i += d
    return plan


def _simulate_trial(
    profile: SubjectProfile, trial: int, cfg: SimulatorConfig, rng: np.random.Generator
) -> tuple[Recording, Annotations]:
    rate = cfg.sample_rate_hz
    plan = _plan_trial(cfg, rng)
    duration_s = plan[-1][2] + 0.5
    n = int(np.ceil(duration_s * rate))
    t = np.arange(n) / rate
    m = len(PAPER_CHANNELS)
    sig = np.zeros((n, m))

    # Operating activity: 1 while operating, lower while requesting or waiting, reached
    # through a first-order lag so that a request's first samples still look like operating.
    target = np.full(n, 0.3)
    for kind, start, stop in plan:
        level = {"keep": 1.0, "give": 0.1, "deliver": 0.3}[kind]
        target[(t >= start) & (t < stop)] = level
    alpha = 1.0 / (cfg.operating_lag_s * rate)
    op = np.empty(n)
    op[0] = target[0]
    for i in range(1, n):
        op[i] = op[i - 1] + alpha * (target[i] - op[i - 1])
    bursts = np.zeros(n)
    hand_motion = np.zeros((n, 6))
    for kind, start, stop in plan:
        if kind != "keep":
            continue
        for _ in range(int(rng.integers(1, 4))):
            centre = rng.uniform(start, stop)
            bursts += _pulse(t, centre, rng.uniform(0.08, 0.2))
        freq = rng.uniform(0.8, 2.0)
        phase = rng.uniform(0, 2 * np.pi, size=6)
        amp = rng.uniform(0.03, 0.08, size=6)
        window = _box(t, start, stop, 0.15)
        hand_motion += window[:, None] * amp * np.sin(2 * np.pi * freq * t[:, None] + phase)
    bursts = np.minimum(bursts, 1.5)

    emg = [_CH[f"Myo.emg{i}"] for i in range(8)]
    env = 0.3 + op[:, None] * (0.5 + 2.5 * bursts[:, None]) * rng.uniform(0.5, 1.5, size=8)
    sig[:, emg] = np.abs(rng.standard_normal((n, 8))) * env
    gyro = [_CH[c] for c in ("Myo.gyro_x", "Myo.gyro_y", "Myo.gyro_z")]
    sig[:, gyro] = op[:, None] * 25.0 * _ar1_noise(rng, (n, 3), 0.6)
    acc = [_CH[c] for c in ("Myo.acceleration_x", "Myo.acceleration_y", "Myo.acceleration_z")]
    sig[:, acc] = op[:, None] * 0.15 * _ar1_noise(rng, (n, 3), 0.5)
    hands = [_CH[f"Kinect.{h}Hand_{a}"] for h in ("left", "right") for a in "xyz"]
    sig[:, hands] = hand_motion
    orient = [_CH[c] for c in ("Myo.roll", "Myo.pitch", "Myo.yaw")]
    sig[:, orient] = 0.1 * np.cumsum(rng.standard_normal((n, 3)), axis=0) / np.sqrt(rate * 10)
    emo = [_CH[f"Epoc.{e}"] for e in ("engagement", "frustration", "meditation", "excitement",
                                      "valence")]
    sig[:, emo] = 0.5 + 0.1 * np.cumsum(rng.standard_normal((n, 5)), axis=0) / np.sqrt(n)
    audio = _CH["Kinect.audioConfidence"]
    sig[:, audio] = 0.05

    gain = profile.cue_gain
    rows = []
    for kind, start, stop in plan:
        if kind == "deliver":
            continue
        length_s = stop - start
        cues = dict.fromkeys(CUE_NAMES, -1)
        talk = glance = 0
        if kind == "give":
            head = start + length_s * np.clip(rng.uniform(0.0, 0.2) + profile.timing_shift,
                                              0.0, 0.5)
            arm = head + length_s * rng.uniform(0.0, 0.15)
            lean = arm + length_s * rng.uniform(0.0, 0.1)
            speech = max(lean + 0.1 * length_s,
                         start + length_s * (rng.uniform(0.35, 0.6) + profile.timing_shift))
            back = stop + rng.uniform(0.3, 1.0)  # the head turns back after the request
            if profile.uses_cue["head_turn"]:
                a = gain["head_turn"]
                sig[:, _CH["Epoc.gyro_y"]] += a * 12.0 * _pulse(t, head + 0.15, 0.1)
                sig[:, _CH["Epoc.gyro_y"]] -= a * 12.0 * _pulse(t, back + 0.15, 0.1)
                sig[:, _CH["Kinect.face_yaw"]] += a * 10.0 * _box(t, head + 0.1, back + 0.1, 0.08)
                for site, sign in (("F7", 1.0), ("F8", -1.0)):  # EEG motion artefact
                    sig[:, _CH[f"Epoc.{site}"]] += sign * a * 6.0 * _pulse(t, head + 0.15, 0.1)
                cues["head_turn"] = _onset_sample(head, start, rate)
            if profile.uses_cue["arm"]:
                a = gain["arm"]
                sig[:, _CH["Myo.roll"]] += a * 0.25 * _box(t, arm, back + 0.5, 0.15)
                sig[:, _CH["Myo.acceleration_y"]] += a * 0.4 * _pulse(t, arm + 0.1, 0.12)
                cues["arm"] = _onset_sample(arm, start, rate)
            if profile.uses_cue["lean"]:
                a = gain["lean"]
                sig[:, _CH["Kinect.lean_x"]] += a * 0.05 * _box(t, lean, back, 0.2)
                cues["lean"] = _onset_sample(lean, start, rate)
            if rng.random() < profile.speech_rate and speech < stop - 0.1:
                a = min(gain["speech"], 1.15)
                sig[:, audio] += a * 0.8 * _box(t, speech, min(stop, speech + 0.9), 0.06)
                cues["speech"] = _onset_sample(speech, start, rate)
            sig[:, _CH["Epoc.engagement"]] += 0.03 * _box(t, start, stop, 0.3)
        else:
            if rng.random() < min(1.0, cfg.p_talk_while_operating * cfg.difficulty):
                s = rng.uniform(start, stop - 0.3)
                sig[:, audio] += 0.5 * _box(t, s, s + rng.uniform(0.3, 0.7), 0.06)
                talk = 1
            if rng.random() < min(1.0, cfg.p_glance_while_operating * cfg.difficulty):
                s = rng.uniform(start, stop - 0.2)
                a = 0.5 * gain["head_turn"]
                sig[:, _CH["Epoc.gyro_y"]] += a * 18.0 * (
                    _pulse(t, s + 0.1, 0.1) - _pulse(t, s + 0.6, 0.1))
                sig[:, _CH["Kinect.face_yaw"]] += a * 20.0 * _box(t, s + 0.1, s + 0.6, 0.08)
                glance = 1
        rows.append({
            "onset": start,
            "duration": length_s,
            "trial_type": kind,
            **{f"cue_{c}_sample": int(v) for c, v in cues.items()},
            "confound_talk": talk,
            "confound_glance": glance,
        })

    # EEG: coloured background activity; EmoState and the rest: sensor noise.
    eeg = [_CH[f"Epoc.{s}"] for s in ("AF3", "F7", "F3", "FC5", "T7", "P7", "O1", "O2", "P8",
                                      "T8", "FC6", "F4", "F8", "AF4")]
    sig[:, eeg] += 2.0 * _NOISE[eeg] * _ar1_noise(rng, (n, len(eeg)), 0.8)
    sig = sig * profile.gains
    sig += profile.noise_scale * _NOISE * _ar1_noise(rng, (n, m), 0.5)
    sig += profile.offsets + profile.drift * (t[:, None] / duration_s)
    sig[:, audio] = np.clip(sig[:, audio], 0.0, 1.0)
    sig[:, emo] = np.clip(sig[:, emo], 0.0, 1.0)

    frame = pd.DataFrame(rows)
    annotations = Annotations.from_frame(
        frame, source=f"simulated subject '{profile.subject}', trial {trial}"
    )
    recording = Recording(
        signals=sig,
        channel_names=PAPER_CHANNELS,
        sample_rate_hz=rate,
        subject=profile.subject,
        trial=trial,
    )
    return recording, annotations


def _onset_sample(time_s: float, start_s: float, rate: float) -> int:
    return int(np.ceil((time_s - start_s) * rate - 1e-9))


def simulate(
    config: SimulatorConfig | None = None,
    *,
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> SyntheticDataset:
    """Simulate the surgical turn-taking dataset.

    Parameters
    ----------
    config : SimulatorConfig, optional
        Defaults give 12 subjects × 5 trials, ≈ 846 give / 1305 keep events.
    seed : int
        Everything is a function of (config, seed); one generator per subject and trial is
        spawned from `np.random.SeedSequence(seed)`.
    progress : callable, optional
        Called as progress(done, total) after each trial.

    Examples
    --------
    >>> ds = simulate(SimulatorConfig(n_subjects=2, n_trials=1), seed=1)
    >>> ev = ds.events
    >>> ev.n_channels, sorted(set(ev.subjects.tolist()))
    (50, ['P01', 'P02'])
    """
    cfg = config if config is not None else SimulatorConfig()
    root = np.random.SeedSequence(seed)
    subject_seeds = root.spawn(cfg.n_subjects)
    recordings, annotations, profiles = [], [], []
    total = cfg.n_subjects * cfg.n_trials
    done = 0
    for s, sseed in enumerate(subject_seeds):
        subject = f"P{s + 1:02d}"
        profile_seed, *trial_seeds = sseed.spawn(cfg.n_trials + 1)
        profile = _make_profile(subject, cfg, np.random.default_rng(profile_seed))
        profiles.append(profile)
        for trial, tseed in enumerate(trial_seeds, start=1):
            rec, ann = _simulate_trial(profile, trial, cfg, np.random.default_rng(tseed))
            recordings.append(rec)
            annotations.append(ann)
            done += 1
            if progress is not None:
                progress(done, total)
    return SyntheticDataset(
        name="synthetic-surgery",
        recordings=tuple(recordings),
        annotations=tuple(annotations),
        profiles=tuple(profiles),
        config=cfg,
        seed=seed,
    )


def simulate_trial(
    subject: str, trial: int, config: SimulatorConfig | None = None, *, seed: int = 0
) -> tuple[Recording, Annotations]:
    """One trial of the simulated dataset, without simulating the others.

    The same recording and annotations as that trial of ``simulate(config, seed=seed)``:
    every subject's and trial's generator is spawned from `np.random.SeedSequence(seed)` by
    its index, so the earlier subjects and trials need not be simulated.

    Parameters
    ----------
    subject : str
        A subject id of the dataset, 'P01' … 'P12' by default.
    trial : int
        A trial number, 1 … n_trials.

    Examples
    --------
    >>> rec, ann = simulate_trial("P02", 1, SimulatorConfig(n_subjects=2, n_trials=1), seed=1)
    >>> rec.subject, rec.trial
    ('P02', 1)
    """
    cfg = config if config is not None else SimulatorConfig()
    subjects = [f"P{s + 1:02d}" for s in range(cfg.n_subjects)]
    if subject not in subjects:
        raise ConfigError(f"The simulated dataset has no subject {subject!r}; its subjects "
                          f"are {subjects[0]} … {subjects[-1]}.")
    if isinstance(trial, bool) or not isinstance(trial, int | np.integer) \
            or not 1 <= trial <= cfg.n_trials:
        raise ConfigError(f"The simulated dataset has no trial {trial!r}; its trials are "
                          f"1 … {cfg.n_trials}.")
    sseed = np.random.SeedSequence(seed).spawn(cfg.n_subjects)[subjects.index(subject)]
    profile_seed, *trial_seeds = sseed.spawn(cfg.n_trials + 1)
    profile = _make_profile(subject, cfg, np.random.default_rng(profile_seed))
    return _simulate_trial(profile, int(trial), cfg, np.random.default_rng(trial_seeds[trial - 1]))
