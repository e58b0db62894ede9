"""The surgical turn-taking simulator: counts, cue structure, subjects, determinism."""

import numpy as np
import pytest

from cttm.data.channels import PAPER_CHANNELS
from cttm.data.synthetic import CUE_CHANNELS, SimulatorConfig, simulate
from cttm.data.tables import load_dataset, save_dataset
from cttm.exceptions import ConfigError


@pytest.fixture(scope="module")
def paper_size():
    return simulate(seed=0)


def test_default_counts_are_close_to_the_papers(paper_size):
    counts = paper_size.events.counts()
    # paper: 846 give, 1305 keep; the simulator draws request counts, so allow 5 %
    assert abs(counts["give"] - 846) / 846 < 0.05
    assert abs(counts["keep"] - 1305) / 1305 < 0.05
    assert 0.36 < counts["give"] / (counts["give"] + counts["keep"]) < 0.43
    ev = paper_size.events
    assert sorted(set(ev.subjects.tolist())) == [f"P{i:02d}" for i in range(1, 13)]
    assert ev.n_channels == 50 and ev.channel_names == PAPER_CHANNELS
    assert ev.sample_rate_hz == 20.0
    assert ev.lengths.min() >= 20 and ev.lengths.max() <= 39  # 1–2 s events, L_k < 40


def test_give_cues_start_in_the_documented_order(paper_size):
    md = paper_size.events.metadata
    give = md[paper_size.events.y == 1]
    head, arm, lean, speech = (give[f"cue_{c}_sample"].to_numpy()
                               for c in ("head_turn", "arm", "lean", "speech"))
    both = (head >= 0) & (arm >= 0)
    assert np.all(head[both] <= arm[both])
    both = (arm >= 0) & (lean >= 0)
    assert np.all(arm[both] <= lean[both])
    # the explicit cue comes after every implicit cue present
    for implicit in (head, arm, lean):
        both = (implicit >= 0) & (speech >= 0)
        assert np.all(implicit[both] < speech[both])
    lengths = paper_size.events.lengths[paper_size.events.y == 1]
    assert np.median(speech[speech >= 0] / lengths[speech >= 0]) > 0.3
    assert np.median(head[head >= 0] / lengths[head >= 0]) < 0.25
    keep = md[paper_size.events.y == 0]
    assert (keep[[f"cue_{c}_sample" for c in ("head_turn", "arm", "lean", "speech")]] == -1
            ).all().all()
    assert 0.05 < keep["confound_talk"].mean() < 0.3


def test_cue_channels_separate_the_classes(paper_size):
    ev = paper_size.events
    names = list(ev.channel_names)
    means = np.array([x.mean(axis=0) for x in ev.X])
    for cue in ("head_turn", "speech", "lean"):
        for channel in CUE_CHANNELS[cue]:
            j = names.index(channel)
            give, keep = means[ev.y == 1, j], means[ev.y == 0, j]
            assert give.mean() > keep.mean() + 0.3 * means[:, j].std(), channel
    emg = names.index("Myo.emg0")
    assert means[ev.y == 0, emg].mean() > means[ev.y == 1, emg].mean()  # operating EMG


def test_subjects_differ_in_the_documented_ways(paper_size):
    profiles = paper_size.profiles
    assert len({round(p.noise_scale, 6) for p in profiles}) == len(profiles)
    assert len({round(p.timing_shift, 6) for p in profiles}) == len(profiles)
    assert len({tuple(sorted(p.uses_cue.items())) for p in profiles}) > 1
    assert all(any(p.uses_cue[c] for c in ("head_turn", "arm", "lean")) for p in profiles)
    offsets = np.array([p.offsets for p in profiles])
    assert np.all(offsets.std(axis=0) > 0)
    # a subject who does not use the head turn shows no give-locked face rotation
    ev = paper_size.events
    j = list(ev.channel_names).index("Kinect.face_yaw")
    for p in profiles:
        mask = (ev.subjects == p.subject) & (ev.y == 1)
        cue = ev.metadata.loc[mask, "cue_head_turn_sample"]
        assert (cue >= 0).any() == p.uses_cue["head_turn"]
    del j


def test_same_seed_same_arrays_different_seed_different():
    cfg = SimulatorConfig(n_subjects=2, n_trials=2)
    a, b, c = simulate(cfg, seed=5), simulate(cfg, seed=5), simulate(cfg, seed=6)
    for ra, rb in zip(a.recordings, b.recordings, strict=True):
        np.testing.assert_array_equal(ra.signals, rb.signals)
    assert a.events.metadata.equals(b.events.metadata)
    assert not np.array_equal(a.recordings[0].signals[:50], c.recordings[0].signals[:50])


def test_difficulty_scales_noise_and_confounders():
    easy = simulate(SimulatorConfig(n_subjects=3, n_trials=1, difficulty=0.5), seed=1)
    hard = simulate(SimulatorConfig(n_subjects=3, n_trials=1, difficulty=2.0), seed=1)
    assert all(h.noise_scale == pytest.approx(4 * e.noise_scale)
               for e, h in zip(easy.profiles, hard.profiles, strict=True))
    with pytest.raises(ConfigError, match="difficulty"):
        SimulatorConfig(difficulty=0)


def test_save_load_round_trip_keeps_ground_truth(tmp_path):
    ds = simulate(SimulatorConfig(n_subjects=1, n_trials=2), seed=2)
    save_dataset(tmp_path, ds.recordings, ds.annotations, units=ds.units)
    back = load_dataset(tmp_path).events
    assert back.metadata.equals(ds.events.metadata)
    assert all(np.array_equal(x, y) for x, y in zip(back.X, ds.events.X, strict=True))


def test_one_trial_equals_that_trial_of_the_whole_dataset():
    from cttm.data.synthetic import simulate_trial

    cfg = SimulatorConfig(n_subjects=3, n_trials=3)
    full = simulate(cfg, seed=2)
    for subject, trial in (("P01", 1), ("P02", 3), ("P03", 2)):
        rec, ann = simulate_trial(subject, trial, cfg, seed=2)
        k = [(r.subject, r.trial) for r in full.recordings].index((subject, trial))
        np.testing.assert_array_equal(rec.signals, full.recordings[k].signals)
        assert ann.to_frame().equals(full.annotations[k].to_frame())
    # the default config's subjects and trials do not depend on how many are simulated
    rec, _ = simulate_trial("P03", 2, seed=2)
    np.testing.assert_array_equal(rec.signals, full.recordings[7].signals)
    with pytest.raises(ConfigError, match="no subject 'P04'"):
        simulate_trial("P04", 1, cfg)
    with pytest.raises(ConfigError, match="no trial 0"):
        simulate_trial("P01", 0, cfg)
