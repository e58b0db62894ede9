"""The study plan: balanced clips, the cross-participant rule, prefixes only, seeded."""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cttm._prefix import prefix_length
from cttm.data.events import EventSet
from cttm.exceptions import ConfigError, DataError
from cttm.study.plan import draw_plan, read_plan, read_stimuli, write_study
from cttm.study.stimulus import FIGURE_ROLES, manifest_videos

TAUS = (0.2, 0.5, 1.0)


def plan_of(events, **kw):
    options = dict(dataset={"name": "tiny"}, n_participants=3, events_per_participant=12,
                   taus=TAUS, raters_per_clip=2, seed=3)
    options.update(kw)
    return draw_plan(events, **options)


def test_clips_are_balanced_by_class_and_tau_and_use_each_event_once(tiny_events):
    plan, _ = plan_of(tiny_events, n_participants=4, events_per_participant=15)
    assert len(plan.clips) == 4 * 15 // 2
    cells = {}
    for c in plan.clips:
        cells[c.label, c.tau] = cells.get((c.label, c.tau), 0) + 1
        assert c.label == tiny_events.y[c.event]
        assert c.n_shown == prefix_length(tiny_events.lengths[c.event], c.tau)
    assert set(cells) == {(lab, t) for lab in (0, 1) for t in TAUS}
    assert max(cells.values()) - min(cells.values()) <= 1
    events = [c.event for c in plan.clips]
    assert len(set(events)) == len(events)
    subjects = [c.subject for c in plan.clips]
    counts = [subjects.count(s) for s in set(subjects)]
    assert max(counts) - min(counts) <= 2  # drawn round-robin over subjects


def test_each_clip_has_r_raters_and_each_participant_k_distinct_clips(tiny_events):
    plan, _ = plan_of(tiny_events, n_participants=4, events_per_participant=15)
    raters = {}
    for p in plan.participants:
        assert len(p.clips) == 15 and len(set(p.clips)) == 15
        for c in p.clips:
            raters[c] = raters.get(c, 0) + 1
    assert set(raters.values()) == {2} and len(raters) == len(plan.clips)
    # Each participant's (class, τ) mix is spread: every cell, within 2 of each other.
    for p in plan.participants:
        cells = [(plan.clip(c).label, plan.clip(c).tau) for c in p.clips]
        counts = [cells.count((lab, t)) for lab in (0, 1) for t in TAUS]
        assert min(counts) >= 1 and max(counts) - min(counts) <= 2


def test_nobody_judges_their_own_recordings(tiny_events):
    mapping = {"A": "P01", "B": "P02", "C": None, "D": "P04"}
    plan, _ = plan_of(tiny_events, participant_subjects=mapping, events_per_participant=12)
    assert [p.code for p in plan.participants] == ["A", "B", "C", "D"]
    for p in plan.participants:
        assert p.subject == mapping[p.code]
        assert all(plan.clip(c).subject != p.subject for c in p.clips)
    # With every participant judging every clip, the mapped subjects cannot be shown.
    plan, _ = plan_of(tiny_events, participant_subjects={"A": "P01", "B": "P02", "C": None},
                      raters_per_clip=3)
    assert {c.subject for c in plan.clips} <= {"P03", "P04"}


def test_the_plan_is_a_function_of_the_seed(tiny_events):
    a, _ = plan_of(tiny_events, seed=5)
    b, _ = plan_of(tiny_events, seed=5)
    c, _ = plan_of(tiny_events, seed=6)
    assert a.to_dict() == b.to_dict()
    assert a.to_dict()["participants"] != c.to_dict()["participants"]
    assert a.seed == 5


def test_a_stimulus_holds_the_prefix_only(tiny_events):
    plan, stimuli = plan_of(tiny_events)
    names = tiny_events.channel_names
    for c in plan.clips:
        s = stimuli[c.clip_id]
        assert s["mode"] == "figure" and s["n_shown"] == c.n_shown
        assert len(s["traces"]) == c.n_shown
        assert s["axis_samples"] == tiny_events.lengths.max()
        yaw = tiny_events.X[c.event][: c.n_shown, names.index(FIGURE_ROLES["head_yaw_deg"])]
        np.testing.assert_allclose(s["figure"]["head_yaw_deg"], yaw, atol=1e-4)
        assert "label" not in s and "tau" not in s


def test_plan_and_stimuli_round_trip(tiny_events, tmp_path):
    plan, stimuli = plan_of(tiny_events)
    write_study(tmp_path, plan, stimuli)
    back = read_plan(tmp_path)
    assert back.to_dict() == plan.to_dict()
    assert read_stimuli(tmp_path, back) == json.loads(json.dumps(stimuli))


@pytest.mark.parametrize(("options", "words"), [
    (dict(n_participants=3, events_per_participant=5, raters_per_clip=2), "multiple of"),
    (dict(n_participants=2, events_per_participant=2, raters_per_clip=2), "cannot give every"),
    (dict(raters_per_clip=4), "exceeds the number of participants"),
    (dict(n_participants=3, events_per_participant=200, raters_per_clip=1), "distinct"),
    (dict(participant_subjects={"A": "nobody", "B": None}), "has no events"),
    (dict(channels=["Kinect.face_yaw", "no.such"]), "not in the dataset"),
    (dict(taus=(0.5, 0.2)), "strictly increasing"),
])
def test_impossible_plans_say_why(tiny_events, options, words):
    with pytest.raises(ConfigError, match=words):
        plan_of(tiny_events, **options)


def test_reading_a_folder_that_is_not_a_study(tmp_path):
    with pytest.raises(DataError, match="no such study folder"):
        read_plan(tmp_path / "absent")
    with pytest.raises(DataError, match="no plan.json"):
        read_plan(tmp_path)
    (tmp_path / "plan.json").write_text("{\"format\": 1}")
    with pytest.raises(DataError, match="not a cttm study plan"):
        read_plan(tmp_path)


def test_videos_named_in_the_manifest(tiny_events, tmp_path):
    (tmp_path / "v.webm").write_bytes(b"\x1a\x45\xdf\xa3")
    (tmp_path / "dataset.toml").write_text(
        'name = "d"\n[[trials]]\nsubject = "P01"\ntrial = "1"\npath = "sub-P01/trial-1"\n'
        'video = "v.webm"\nvideo_offset_s = 0.5\n')
    videos = manifest_videos(tmp_path)
    assert videos == {("P01", "1"): {"path": str((tmp_path / "v.webm").resolve()),
                                     "offset_s": 0.5}}
    plan, stimuli = plan_of(tiny_events, videos=videos)
    shown = [c for c in plan.clips if c.subject == "P01"]
    assert shown
    for c in shown:
        s = stimuli[c.clip_id]
        assert s["mode"] == "video"
        assert s["start_s"] == pytest.approx(c.onset_s - 0.5)
        assert s["stop_s"] - s["start_s"] == pytest.approx(c.n_shown / 20.0)
    assert all(stimuli[c.clip_id]["mode"] == "figure" for c in plan.clips if c.subject != "P01")
    (tmp_path / "dataset.toml").write_text(
        '[[trials]]\nsubject = "P01"\ntrial = "1"\npath = "x"\nvideo = "missing.mp4"\n')
    with pytest.raises(DataError, match="missing.mp4"):
        manifest_videos(tmp_path)


def test_other_recordings_are_shown_as_their_channels(tiny_events):
    names = [c for c in tiny_events.channel_names if c.startswith("Epoc.")][:8]
    cols = [tiny_events.channel_names.index(c) for c in names]
    events = EventSet(X=[x[:, cols] for x in tiny_events.X], y=tiny_events.y,
                      subjects=tiny_events.subjects, trials=tiny_events.trials,
                      onsets_s=tiny_events.onsets_s, channel_names=names,
                      sample_rate_hz=tiny_events.sample_rate_hz)
    plan, stimuli = plan_of(events)
    assert plan.stimulus["modes"] == ["traces"]
    assert plan.stimulus["channels"] == names[:6]  # the first six when none are chosen
    c = plan.clips[0]
    s = stimuli[c.clip_id]
    assert "figure" not in s and len(s["traces"][0]) == 6
    lo, hi = plan.stimulus["scales"][names[0]]
    np.testing.assert_allclose([row[0] for row in s["traces"]],
                               np.clip((events.X[c.event][: c.n_shown, 0] - lo) / (hi - lo),
                                       -0.25, 1.25), atol=1e-4)
    chosen, _ = plan_of(events, channels=names[5:7])
    assert chosen.stimulus["channels"] == names[5:7]


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(n=st.integers(1, 6), k=st.integers(1, 14), r=st.integers(1, 4),
       n_taus=st.integers(1, 4), mapped=st.integers(0, 3), seed=st.integers(0, 10_000))
def test_every_plan_keeps_the_rules_or_says_why_not(tiny_events, n, k, r, n_taus, mapped,
                                                    seed):
    taus = (0.1, 0.4, 0.7, 1.0)[:n_taus]
    mapping = {f"Q{i}": (f"P0{i + 1}" if i < mapped else None) for i in range(n)}
    try:
        plan, stimuli = plan_of(tiny_events, n_participants=n, events_per_participant=k,
                                raters_per_clip=r, taus=taus, seed=seed,
                                participant_subjects=mapping)
    except ConfigError:
        return  # an impossible combination, refused with a message
    raters: dict[str, int] = {}
    for p in plan.participants:
        assert len(p.clips) == k and len(set(p.clips)) == k
        for c in p.clips:
            assert plan.clip(c).subject != p.subject
            raters[c] = raters.get(c, 0) + 1
    assert set(raters.values()) == {r} and set(raters) == set(plan.clip_index)
    assert len({c.event for c in plan.clips}) == len(plan.clips)
    cells = [(c.label, c.tau) for c in plan.clips]
    counts = [cells.count((lab, t)) for lab in (0, 1) for t in taus]
    assert min(counts) >= 1 and max(counts) - min(counts) <= 1
    assert set(stimuli) == set(plan.clip_index)
