"""χ² ranking on the simulator's data finds the channels that carry the designed cues.

The simulator (`cttm.data.synthetic`) drives give events through the head-turn
(`Epoc.gyro_y`, `Kinect.face_yaw`), arm (`Myo.roll`, `Myo.acceleration_y`), lean
(`Kinect.lean_x`) and speech (`Kinect.audioConfidence`) cues, and keep events through
operating signatures (EMG, hands, Myo gyroscope/acceleration). With 4 subjects × 2 trials
(seed 0) a subject may not use every implicit cue, so the test asks that the top 10 be
dominated by cue channels, led by one, and that everything in it be a designed signal —
never an EEG or EmoState channel, which carry only weak artefacts.
"""

import numpy as np
import pytest
from scipy.stats import chi2_contingency

from cttm.features import FeatureExtractor, binarize_two_means

synthetic = pytest.importorskip("cttm.data.synthetic")


@pytest.fixture(scope="module")
def events():
    ds = synthetic.simulate(synthetic.SimulatorConfig(n_subjects=4, n_trials=2), seed=0)
    return ds.events


@pytest.fixture(scope="module")
def fitted(events):
    return FeatureExtractor(channel_names=events.channel_names).fit(events.X, events.y)


def test_top_encodings_come_from_the_cue_channels(fitted):
    cue = {c for chans in synthetic.CUE_CHANNELS.values() for c in chans}
    designed = cue | set(synthetic.OPERATING_CHANNELS)
    top = fitted.ranking_["channel"].iloc[:10].tolist()
    assert top[0] in cue
    assert sum(c in cue for c in top) >= 8, top
    assert set(top) <= designed, top  # so no EEG or EmoState channel
    assert fitted.selected_names_ == fitted.ranking_["name"].iloc[:10].tolist()


def test_ranking_is_stable_under_permutation_of_events(events, fitted):
    perm = np.random.default_rng(0).permutation(len(events.X))
    X = [events.X[i] for i in perm]
    again = FeatureExtractor(channel_names=events.channel_names).fit(X, events.y[perm])
    assert again.ranking_["name"].tolist() == fitted.ranking_["name"].tolist()
    np.testing.assert_allclose(again.ranking_["chi2"], fitted.ranking_["chi2"], rtol=1e-12)


def test_top_statistic_matches_scipy(events, fitted):
    from cttm.features import filter_bank, standardize
    from cttm.features.smoothing import ewma

    name = fitted.ranking_["name"].iloc[0]
    column = fitted.encoding_names_.index(name)
    frames = np.concatenate([
        filter_bank(standardize(ewma(x, 0.2), fitted.mean_, fitted.scale_))[:, column]
        for x in events.X
    ])
    labels = np.repeat(events.y, [x.shape[0] for x in events.X])
    b = binarize_two_means(frames)
    table = [[np.sum(b & (labels == 1)), np.sum(b & (labels == 0))],
             [np.sum(~b & (labels == 1)), np.sum(~b & (labels == 0))]]
    expected = chi2_contingency(table, correction=False)[0]
    assert fitted.ranking_["chi2"].iloc[0] == pytest.approx(expected, rel=1e-10)
