"""The study plan: which clips are drawn, who judges which, in what order; written with its seed.

A clip is one event shown up to one pause point τ of the grid. The plan draws a pool of
clips balanced by class and τ (every (class, τ) cell gets the same number of clips, ±1)
and by recorded subject (events are drawn round-robin over subjects), uses every event at
most once (a participant who saw an event to τ = 0.8 would know it at τ = 0.2), and gives
each clip to R participants (the raters of Fleiss' κ), none of whom is the clip's recorded
subject (the cross-participant rule; `participant_subjects` says who is whom). Each
participant judges K clips in an order of their own. Everything is a function of the
events, the options and the seed.

A study folder holds::

    STUDY/
      plan.json        this plan (dataset, τ grid, seed, clips with labels, participants)
      stimuli.json     what is shown of each clip (cttm.study.stimulus): its prefix only
      answers.sqlite   the answers (cttm.study.store), created on the first serve
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cttm._prefix import prefix_length
from cttm._validation import check_positive_int, check_taus
from cttm._version import __version__
from cttm.data.events import EventSet
from cttm.exceptions import ConfigError, DataError
from cttm.study.stimulus import (
    build_stimulus,
    channel_scales,
    choose_channels,
    stimulus_mode,
)

__all__ = ["DEFAULT_CONSENT", "DEFAULT_INSTRUCTIONS", "PLAN_FILE", "STIMULI_FILE", "Clip",
           "Participant", "StudyPlan", "create_study", "dataset_fingerprint", "draw_plan",
           "plan_digest", "read_participant_map", "read_plan",
           "read_stimuli", "write_study"]

PLAN_FILE = "plan.json"
STIMULI_FILE = "stimuli.json"
PLAN_FORMAT = 1

DEFAULT_INSTRUCTIONS = (
    "You will see short clips of a person at work. Each clip starts at the beginning of an "
    "action and stops before the action ends. When it stops, say what the person is doing: "
    "KEEP — they go on with their own task (they keep the turn), or GIVE — they are about to "
    "ask someone for something (they hand the turn over). Answer as quickly and as "
    "accurately as you can. If you cannot tell, answer NOT SURE. Keys: K = keep, G = give, "
    "N = not sure; or click the buttons."
)
DEFAULT_CONSENT = (
    "I agree to take part in this study. I understand that my answers, my response times "
    "and the name of my web browser are stored under my participant code only, that no "
    "other information about me is recorded, and that I may stop at any time."
)


@dataclass(frozen=True)
class Clip:
    """One event shown up to one pause point.

    Attributes
    ----------
    clip_id : str
    event : int
        Index of the event in the dataset's EventSet.
    subject, trial : str
        The recorded subject and trial of the event.
    label : int
        1 = give, 0 = keep (never sent to the page).
    tau : float
        The pause point τ: the clip shows n_shown = max(1, ⌈τ·L⌉) of L samples.
    n_samples, n_shown : int
    onset_s : float
        The event's onset in its recording.
    """

    clip_id: str
    event: int
    subject: str
    trial: str
    label: int
    tau: float
    n_samples: int
    n_shown: int
    onset_s: float


@dataclass(frozen=True)
class Participant:
    """A participant code, the recorded subject the participant is (if any), and their
    clips in presentation order."""

    code: str
    subject: str | None
    clips: tuple[str, ...]


@dataclass(frozen=True)
class StudyPlan:
    """The whole plan of one study (written as plan.json)."""

    dataset: dict[str, Any]
    taus: tuple[float, ...]
    seed: int
    raters_per_clip: int
    events_per_participant: int
    break_every: int
    clips: tuple[Clip, ...]
    participants: tuple[Participant, ...]
    stimulus: dict[str, Any]
    instructions: str = DEFAULT_INSTRUCTIONS
    consent: str = DEFAULT_CONSENT
    command: str = ""
    cttm_version: str = __version__
    format: int = PLAN_FORMAT
    clip_index: dict[str, Clip] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "clip_index", {c.clip_id: c for c in self.clips})

    def clip(self, clip_id: str) -> Clip:
        return self.clip_index[clip_id]

    def participant(self, code: str) -> Participant | None:
        for p in self.participants:
            if p.code == code:
                return p
        return None

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out.pop("clip_index")
        out["taus"] = list(self.taus)
        out["clips"] = [asdict(c) for c in self.clips]
        out["participants"] = [{"code": p.code, "subject": p.subject, "clips": list(p.clips)}
                               for p in self.participants]
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = PLAN_FILE) -> StudyPlan:
        try:
            if data.get("format") != PLAN_FORMAT:
                raise DataError(f"{where}: plan format {data.get('format')!r}; this cttm "
                                f"reads format {PLAN_FORMAT}.")
            clips = tuple(Clip(**c) for c in data["clips"])
            participants = tuple(Participant(code=p["code"], subject=p["subject"],
                                             clips=tuple(p["clips"]))
                                 for p in data["participants"])
            fields = {k: data[k] for k in ("dataset", "seed", "raters_per_clip",
                                           "events_per_participant", "break_every",
                                           "stimulus", "instructions", "consent", "command",
                                           "cttm_version", "format")}
            plan = cls(taus=tuple(float(t) for t in data["taus"]), clips=clips,
                       participants=participants, **fields)
        except (KeyError, TypeError) as exc:
            raise DataError(f"{where}: not a cttm study plan ({type(exc).__name__}: {exc}).") \
                from None
        known = plan.clip_index
        for p in plan.participants:
            missing = [c for c in p.clips if c not in known]
            if missing:
                raise DataError(f"{where}: participant {p.code!r} lists unknown clips "
                                f"{missing[:3]}.")
        return plan


def dataset_fingerprint(events: EventSet) -> str:
    """sha256 of the events (labels, subjects, trials, onsets, lengths, values, channels):
    a study belongs to the dataset with this fingerprint."""
    digest = hashlib.sha256()
    for arr in (events.y.astype(np.int64), events.lengths,
                np.asarray(events.onsets_s, dtype=np.float64)):
        digest.update(np.ascontiguousarray(arr).tobytes())
    for text in (*events.subjects.astype(str), *events.trials.astype(str),
                 *events.channel_names, repr(float(events.sample_rate_hz))):
        digest.update(text.encode("utf-8") + b"\0")
    for x in events.X:
        digest.update(np.ascontiguousarray(x, dtype=np.float64).tobytes())
    return digest.hexdigest()


def _participant_codes(n: int, participant_subjects: Mapping[str, str | None] | None
                       ) -> list[tuple[str, str | None]]:
    if participant_subjects:
        codes = list(participant_subjects)
        bad = [c for c in codes if not isinstance(c, str) or not c.strip()
               or not c.replace("-", "").replace("_", "").isalnum()]
        if bad:
            raise ConfigError(f"Participant codes must be letters, digits, '-' or '_'. Got "
                              f"{bad[0]!r}.")
        return [(c, None if participant_subjects[c] in (None, "") else
                 str(participant_subjects[c])) for c in codes]
    width = max(2, len(str(n)))
    return [(f"P{i + 1:0{width}d}", None) for i in range(n)]


def _draw_events(events: EventSet, label: int, n: int, subjects: Sequence[str],
                 rng: np.random.Generator) -> list[int]:
    """`n` distinct events of one class, drawn round-robin over `subjects`."""
    queues = []
    for s in rng.permutation(subjects):
        idx = np.flatnonzero((events.y == label) & (events.subjects.astype(str) == s))
        queues.append(list(rng.permutation(idx)))
    drawn: list[int] = []
    while len(drawn) < n and any(queues):
        for q in queues:
            if q and len(drawn) < n:
                drawn.append(int(q.pop()))
    return drawn


def draw_plan(
    events: EventSet,
    *,
    dataset: Mapping[str, Any],
    n_participants: int = 12,
    events_per_participant: int = 40,
    taus: Sequence[float] = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0),
    raters_per_clip: int = 3,
    seed: int = 0,
    participant_subjects: Mapping[str, str | None] | None = None,
    break_every: int = 20,
    channels: Sequence[str] | None = None,
    playback_rate: float = 1.0,
    videos: Mapping[tuple[str, str], Mapping[str, Any]] | None = None,
    instructions: str = DEFAULT_INSTRUCTIONS,
    consent: str = DEFAULT_CONSENT,
    command: str = "",
) -> tuple[StudyPlan, dict[str, Any]]:
    """Draw and assign the clips of a study; returns the plan and the clips' stimuli.

    Parameters
    ----------
    events : EventSet
        The dataset's events E_k (§III).
    dataset : mapping
        How the plan names the dataset: at least ``name``; ``spec`` as given.
    n_participants : int
        N (ignored when `participant_subjects` gives the codes).
    events_per_participant : int
        K, the clips each participant judges.
    taus : sequence of float
        The grid of pause points.
    raters_per_clip : int
        R, participants judging each clip (N·K must be a multiple of R).
    participant_subjects : mapping, optional
        Participant code -> the recorded subject that participant is (None if none):
        nobody judges a clip of their own recordings.
    break_every : int
        A break is offered after this many clips (0: none).
    channels : sequence of str, optional
        Channels drawn as traces (default: see `cttm.study.stimulus.choose_channels`).
    playback_rate : float
        Speed of the playback: 1 is real time (the paper's videos), 0.5 half speed.
    videos : mapping, optional
        (subject, trial) -> {"path", "offset_s"} (`manifest_videos`).
    """
    tau_grid = check_taus(taus)
    codes = _participant_codes(
        check_positive_int(n_participants, "n_participants"), participant_subjects)
    n = len(codes)
    k = check_positive_int(events_per_participant, "events_per_participant")
    r = check_positive_int(raters_per_clip, "raters_per_clip")
    if isinstance(break_every, bool) or not isinstance(break_every, int) or break_every < 0:
        raise ConfigError(f"The 'break_every' parameter must be an int >= 0 (0: no breaks). "
                          f"Got {break_every!r}.")
    rate = float(playback_rate) if isinstance(playback_rate, int | float) and \
        not isinstance(playback_rate, bool) else float("nan")
    if not 0.1 <= rate <= 16.0:
        raise ConfigError(f"The 'playback_rate' parameter must be a number in [0.1, 16] "
                          f"(1 = real time). Got {playback_rate!r}.")
    if r > n:
        raise ConfigError(f"The 'raters_per_clip' parameter ({r}) exceeds the number of "
                          f"participants ({n}).")
    if (n * k) % r:
        raise ConfigError(f"participants × events_per_participant ({n} × {k} = {n * k}) must "
                          f"be a multiple of raters_per_clip ({r}): each clip is judged by "
                          f"{r} participants.")
    n_clips = n * k // r
    cells = [(label, float(t)) for t in tau_grid for label in (1, 0)]
    if n_clips < len(cells):
        raise ConfigError(
            f"{n_clips} clips (participants × events_per_participant / raters_per_clip) "
            f"cannot give every τ of {tau_grid.tolist()} a clip of each class "
            f"({len(cells)} needed): raise the number of participants or of events per "
            "participant, lower raters_per_clip, or use fewer τ.")
    known_subjects = set(events.subjects.astype(str))
    for code, subject in codes:
        if subject is not None and subject not in known_subjects:
            raise ConfigError(f"Participant {code!r} is mapped to subject {subject!r}, which "
                              f"has no events; subjects: {', '.join(sorted(known_subjects))}.")
    # A subject's events can be shown only where R participants are not that subject.
    usable = sorted(s for s in known_subjects
                    if sum(subject != s for _, subject in codes) >= r)
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    per_cell = np.full(len(cells), n_clips // len(cells))
    per_cell[rng.permutation(len(cells))[: n_clips % len(cells)]] += 1
    # The events of each class, drawn round-robin over subjects, take their class's τ in
    # a random order: handing them out in turn would tie subject to τ whenever the number
    # of subjects and of τ share a factor (subject 1 always at τ = 0.1, ...).
    clip_cells: list[tuple[int, int, float]] = []
    for label in (1, 0):
        spread = [t for (lab, t), m in zip(cells, per_cell, strict=True) if lab == label
                  for _ in range(int(m))]
        spread = [spread[i] for i in rng.permutation(len(spread))]
        drawn = _draw_events(events, label, len(spread), usable, rng)
        if len(drawn) < len(spread):
            name = "give" if label == 1 else "keep"
            raise ConfigError(
                f"The plan needs {len(spread)} distinct {name} events (each event is "
                f"shown at one τ only) but the dataset has {len(drawn)} that {r} participants "
                "who are not their subject can judge: fewer participants or events per "
                "participant, more raters per clip, or fewer participants who are recorded "
                "subjects.")
        clip_cells += [(e, label, t) for e, t in zip(drawn, spread, strict=True)]
    order = rng.permutation(len(clip_cells))
    width = len(str(n_clips))
    clips = []
    for j, i in enumerate(order):
        e, label, t = clip_cells[i]
        length = int(events.lengths[e])
        clips.append(Clip(clip_id=f"c{j + 1:0{width}d}", event=e,
                          subject=str(events.subjects[e]), trial=str(events.trials[e]),
                          label=int(label), tau=float(t), n_samples=length,
                          n_shown=prefix_length(length, t), onset_s=float(events.onsets_s[e])))
    assignment = _assign(clips, codes, k, r, rng)
    participants = tuple(
        Participant(code=code, subject=subject,
                    clips=tuple(assignment[code][i] for i in rng.permutation(k)))
        for code, subject in codes)
    trace_channels = choose_channels(events.channel_names, channels)
    scales = channel_scales(events, trace_channels)
    axis = int(events.lengths.max())
    videos = dict(videos or {})
    stimuli, modes = {}, set()
    for c in clips:
        video = videos.get((c.subject, c.trial))
        mode = stimulus_mode(events.channel_names, video is not None)
        modes.add(mode)
        stimuli[c.clip_id] = build_stimulus(events, c.event, c.tau, mode=mode,
                                            channels=trace_channels, scales=scales,
                                            axis_samples=axis, video=video)
        if video is not None:
            stimuli[c.clip_id]["video"] = str(video["path"])
    counts = events.counts()
    dataset_block = {
        **dict(dataset), "fingerprint": dataset_fingerprint(events), "n_events": len(events),
        "counts": {"give": counts["give"], "keep": counts["keep"]},
        "n_subjects": int(np.unique(events.subjects).size),
        "sample_rate_hz": float(events.sample_rate_hz), "n_channels": events.n_channels,
    }
    plan = StudyPlan(
        dataset=dataset_block, taus=tuple(float(t) for t in tau_grid), seed=int(seed),
        raters_per_clip=r, events_per_participant=k, break_every=int(break_every),
        clips=tuple(clips), participants=participants,
        stimulus={"modes": sorted(modes), "channels": trace_channels, "scales": scales,
                  "axis_samples": axis, "playback_rate": rate},
        instructions=instructions, consent=consent, command=command)
    return plan, stimuli


def _assign(clips: Sequence[Clip], codes: Sequence[tuple[str, str | None]], k: int, r: int,
            rng: np.random.Generator) -> dict[str, list[str]]:
    """Each clip to R participants who are not its subject; K clips each.

    Clips whose subject is a participant go first (they have the fewest candidates), the
    rest in turn over the (class, τ) cells; each clip goes to the eligible participants
    with the most room left and, among those, the fewest clips of its cell so far (ties in
    random order), so every participant's clips spread over the cells.
    """
    subject_of = dict(codes)
    constrained = {s for s in subject_of.values() if s is not None}
    rank: dict[tuple[int, float], int] = {}
    turn = []
    for clip in clips:
        cell = (clip.label, clip.tau)
        turn.append(rank.get(cell, 0))
        rank[cell] = turn[-1] + 1
    order = sorted(range(len(clips)), key=lambda i: (
        clips[i].subject not in constrained, turn[i], clips[i].tau, clips[i].label))
    room = {code: k for code, _ in codes}
    in_cell: dict[tuple[str, int, float], int] = {}
    assigned: dict[str, list[str]] = {code: [] for code, _ in codes}
    for i in order:
        clip = clips[i]
        priority = rng.permutation(len(codes))
        eligible = [(room[code], -in_cell.get((code, clip.label, clip.tau), 0), priority[j],
                     code) for j, (code, subject) in enumerate(codes)
                    if room[code] > 0 and subject != clip.subject]
        if len(eligible) < r:
            raise ConfigError(
                f"Clip {clip.clip_id} (subject {clip.subject!r}) needs {r} participants who "
                f"are not subject {clip.subject!r} and still have room, but only "
                f"{len(eligible)} have: with this participant↔subject mapping the "
                "cross-participant rule cannot be kept; map fewer participants to recorded "
                "subjects, add participants, or lower raters_per_clip.")
        for *_, code in sorted(eligible, reverse=True)[:r]:
            room[code] -= 1
            key = (code, clip.label, clip.tau)
            in_cell[key] = in_cell.get(key, 0) + 1
            assigned[code].append(clip.clip_id)
    return assigned


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    tmp.replace(path)


def write_study(folder: str | Path, plan: StudyPlan, stimuli: Mapping[str, Any]) -> Path:
    """Write plan.json and stimuli.json into `folder` (created)."""
    root = Path(folder)
    root.mkdir(parents=True, exist_ok=True)
    _write_json(root / STIMULI_FILE, dict(stimuli))
    _write_json(root / PLAN_FILE, plan.to_dict())
    return root


def plan_digest(folder: str | Path) -> str:
    """sha256 of plan.json's bytes: the answers database is bound to this digest."""
    return hashlib.sha256((Path(folder) / PLAN_FILE).read_bytes()).hexdigest()


def read_plan(folder: str | Path) -> StudyPlan:
    """Read a study folder's plan; a DataError names what is missing or wrong."""
    root = Path(folder)
    path = root / PLAN_FILE
    if not root.is_dir():
        raise DataError(f"{root}: no such study folder; create one with 'cttm study create'.")
    if not path.is_file():
        raise DataError(f"{root}: no {PLAN_FILE}; is this a study folder made by "
                        "'cttm study create'?")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}: not readable as JSON ({exc}).") from None
    if not isinstance(data, dict):
        raise DataError(f"{path}: not a cttm study plan.")
    return StudyPlan.from_dict(data, where=str(path))


def read_stimuli(folder: str | Path, plan: StudyPlan) -> dict[str, Any]:
    """Read stimuli.json and check it holds every clip of `plan`."""
    path = Path(folder) / STIMULI_FILE
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}: not readable ({exc}); recreate the study.") from None
    missing = [c.clip_id for c in plan.clips if c.clip_id not in data]
    if missing:
        raise DataError(f"{path}: no stimulus for clips {missing[:3]}; recreate the study.")
    return data


def read_participant_map(path: str | Path) -> dict[str, str | None]:
    """A participant ↔ subject table: TSV with columns ``participant`` and ``subject``
    (empty where the participant is not a recorded subject), one row per participant."""
    import csv

    path = Path(path)
    try:
        with path.open(encoding="utf-8", newline="") as fh:
            reader = csv.DictReader(fh, delimiter="\t")
            if reader.fieldnames is None or not {"participant", "subject"} <= set(
                    reader.fieldnames):
                raise DataError(f"{path}: needs the tab-separated columns 'participant' and "
                                f"'subject'. Got {reader.fieldnames}.")
            mapping: dict[str, str | None] = {}
            for line, row in enumerate(reader, start=2):
                code = (row["participant"] or "").strip()
                if not code:
                    raise DataError(f"{path}: row {line}: empty participant code.")
                if code in mapping:
                    raise DataError(f"{path}: row {line}: participant {code!r} listed twice.")
                mapping[code] = (row["subject"] or "").strip() or None
    except OSError as exc:
        raise DataError(f"{path}: {exc.strerror or exc}.") from None
    if not mapping:
        raise DataError(f"{path}: lists no participants.")
    return mapping


def create_study(folder: str | Path, events: EventSet, *, dataset: Mapping[str, Any],
                 dataset_folder: str | Path | None = None, **options: Any) -> StudyPlan:
    """Draw a plan (`draw_plan` options) and write the study folder.

    Where `dataset_folder` is a dataset folder whose manifest names videos, the clips of
    those trials show the video. A folder that already holds answers is never replaced.
    """
    from cttm.study.stimulus import manifest_videos

    root = Path(folder)
    if (root / "answers.sqlite").exists():
        raise ConfigError(f"{root} holds the answers of a study (answers.sqlite); a new plan "
                          "would orphan them. Choose another folder.")
    videos = manifest_videos(dataset_folder) if dataset_folder is not None else {}
    plan, stimuli = draw_plan(events, dataset=dataset, videos=videos, **options)
    write_study(root, plan, stimuli)
    return plan
