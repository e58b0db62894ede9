"""Live CTTM extends the previous prefix's state: the offline P(give), bit for bit, without
predicting the whole prefix again."""

from __future__ import annotations

import numpy as np
import pytest

from cttm.data.segment import segment
from cttm.exceptions import DataError
from cttm.models.cttm import CTTMPrefixState
from cttm.stream.online import event_windows, stream_recording
from cttm.stream.predictor import StreamingPredictor, TriggerPolicy

from .conftest import TAUS


@pytest.fixture(scope="module")
def causal_cttm_event_model(training_data):
    from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig
    from cttm.data.channels import PAPER_CHANNELS
    from cttm.models.cttm import CTTMClassifier
    from cttm.stream.training import fit_event_model

    cfg = CTTMConfig(features=FeatureConfig(n_selected=3, filter_alignment="causal"),
                     training=TrainingConfig(n_presentations=40))
    ev = training_data.events
    return fit_event_model(CTTMClassifier(cfg, taus=TAUS, random_state=0), list(ev.X), ev.y,
                           ev.groups, channel_names=PAPER_CHANNELS, sample_rate_hz=20.0,
                           method="cttm")


def _refuse_whole_prefix_predictions(model, monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the whole prefix was predicted again")

    for name in ("predict_proba", "predict", "predict_with_proba_taus"):
        monkeypatch.setattr(model, name, refuse)


@pytest.mark.parametrize("which", ["causal_cttm_event_model", "cttm_event_model"])
def test_a_replayed_recording_gives_the_offline_p_give_of_every_prefix_incrementally(
        which, request, held_out_trial, monkeypatch):
    model, spec = request.getfixturevalue(which)
    rec, ann = held_out_trial
    spec = spec.with_policy(TriggerPolicy(threshold=1.0, min_samples=100))  # never decides
    events, _ = segment(rec, ann, max_samples=spec.max_samples)
    expected = {}
    for k, x in enumerate(events.X):
        for n in range(1, x.shape[0] + 1):
            expected[(k, n)] = float(model.predict_proba([x[:n]], tau=spec.tau_at(n))[0, 1])
    _refuse_whole_prefix_predictions(model, monkeypatch)
    trace, decisions = stream_recording(model, spec, rec, ann)
    assert decisions == []
    streamed = {}
    for k, ev in enumerate(event_windows(rec, ann)):
        for i in range(ev.start, ev.stop):
            if np.isfinite(trace.p_give[i]):
                streamed[(k, i - ev.start + 1)] = float(trace.p_give[i])
    assert len(events) >= 3 and set(streamed) == set(expected)
    assert streamed == expected  # bit for bit
    assert len({round(v, 6) for v in expected.values()}) > 5  # not a constant


def test_the_prefix_state_keeps_only_final_samples_in_the_networks(causal_cttm_event_model,
                                                                   cttm_event_model,
                                                                   held_out_trial):
    rec, _ = held_out_trial
    x = rec.signals[:12]
    for (model, _), lookahead in ((causal_cttm_event_model, 0), (cttm_event_model, 2)):
        state = model.start_prefix()
        assert isinstance(state, CTTMPrefixState) and state.lookahead == lookahead
        for n in range(1, x.shape[0] + 1):
            state.extend(x[n - 1])
            assert state.n_samples == n
            assert all(t.n_samples == max(0, n - lookahead) for t in state._spiking._trunks)
            assert all(t.time_ms == 5 * max(0, n - lookahead) for t in state._spiking._trunks)
            np.testing.assert_array_equal(state.predict_proba(1.0),
                                          model.predict_proba([x[:n]], tau=1.0)[0])
        assert state.n_restarts == 0


def test_the_prefix_state_refuses_a_wrong_sample_and_an_empty_prediction(cttm_event_model):
    model, _ = cttm_event_model
    state = model.start_prefix()
    with pytest.raises(DataError, match="empty"):
        state.predict_proba(1.0)
    with pytest.raises(DataError, match="channels but the model was fitted on"):
        state.extend(np.zeros(3))


def test_incremental_false_predicts_the_whole_prefix(cttm_event_model, held_out_trial):
    model, spec = cttm_event_model
    rec, _ = held_out_trial
    pred = StreamingPredictor(model, spec, incremental=False)
    pred.onset(float(rec.times_s[0]))
    pred.step(rec.signals[0], float(rec.times_s[0]))
    assert pred._prefix is None and pred.n_predictions == 1
    # made once with the predictor and cleared at every onset, not made per event
    live = StreamingPredictor(model, spec)
    state = live._prefix
    assert isinstance(state, CTTMPrefixState)
    for onset in (0, 5):
        live.onset(float(rec.times_s[onset]))
        for i in range(onset, onset + 3):
            live.step(rec.signals[i], float(rec.times_s[i]))
        assert live._prefix is state and state.n_samples == 3


def test_a_fixed_response_duration_runs_each_prefix_to_it(training_data, held_out_trial):
    """With DescriptorConfig(fixed_duration_ms=250) every response lasts 250 ms whatever n:
    the silent tail is 250 − 5n ms, not 50."""
    from cttm.config import CTTMConfig, DescriptorConfig, FeatureConfig, TrainingConfig
    from cttm.models.cttm import CTTMClassifier

    cfg = CTTMConfig(features=FeatureConfig(n_selected=2),
                     training=TrainingConfig(n_presentations=20),
                     descriptor=DescriptorConfig(fixed_duration_ms=250))
    ev = training_data.events
    model = CTTMClassifier(cfg, taus=(1.0,), random_state=0).fit(list(ev.X), ev.y)
    rec, _ = held_out_trial
    x = rec.signals[:30]
    state = model.start_prefix()
    for n in range(1, x.shape[0] + 1):
        state.extend(x[n - 1])
        assert all(b.time_ms == 250 for b in state._spiking.branches)
        np.testing.assert_array_equal(state.predict_proba(1.0),
                                      model.predict_proba([x[:n]], tau=1.0)[0])


def _small_plus(**params):
    from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig
    from cttm.models.cttm_plus import CTTMPlusClassifier

    cfg = CTTMConfig(features=FeatureConfig(n_selected=3),
                     training=TrainingConfig(n_presentations=30))
    return CTTMPlusClassifier(cfg, taus=TAUS, random_state=0, **{
        "n_features": (2, 3), "readout": "lr", **params})


@pytest.fixture(scope="module")
def plus_event_model(training_data):
    from cttm.data.channels import PAPER_CHANNELS
    from cttm.stream.training import fit_event_model

    ev = training_data.events
    return fit_event_model(_small_plus(descriptor=("nhnf", "windowed"), readout=(
        "svm-macro", "lr")), list(ev.X), ev.y, ev.groups, channel_names=PAPER_CHANNELS,
        sample_rate_hz=20.0, method="cttm-plus")


def test_cttm_plus_streams_the_offline_p_give_of_every_prefix_incrementally(
        plus_event_model, held_out_trial, monkeypatch):
    from cttm.models.cttm_plus import CTTMPlusPrefixState

    model, spec = plus_event_model
    rec, ann = held_out_trial
    spec = spec.with_policy(TriggerPolicy(threshold=1.0, min_samples=100))  # never decides
    events, _ = segment(rec, ann, max_samples=spec.max_samples)
    expected = {(k, n): float(model.predict_proba([x[:n]], tau=spec.tau_at(n))[0, 1])
                for k, x in enumerate(events.X) for n in range(1, x.shape[0] + 1)}
    assert isinstance(StreamingPredictor(model, spec)._prefix, CTTMPlusPrefixState)
    _refuse_whole_prefix_predictions(model, monkeypatch)
    trace, decisions = stream_recording(model, spec, rec, ann)
    streamed = {(k, i - ev.start + 1): float(trace.p_give[i])
                for k, ev in enumerate(event_windows(rec, ann))
                for i in range(ev.start, ev.stop) if np.isfinite(trace.p_give[i])}
    assert decisions == [] and len(events) >= 3
    assert streamed == expected  # bit for bit
    assert len({round(v, 6) for v in expected.values()}) > 5


@pytest.mark.parametrize("params", [
    {"descriptor": "nhnf"}, {"descriptor": "windowed", "n_windows": 3},
    {"descriptor": "nhnf-no-tail"}, {"descriptor": "input"},
    {"descriptor": ("nhnf", "windowed"), "selection": "per-tau"},
], ids=["nhnf", "windowed", "no-tail", "input", "per-tau-fronts"])
def test_every_cttm_plus_descriptor_is_extended_exactly(params, training_data, held_out_trial):
    ev = training_data.events
    model = _small_plus(**params).fit(list(ev.X), ev.y, groups=ev.groups)
    rec, _ = held_out_trial
    x = rec.signals[:14]
    state = model.start_prefix()
    for n in range(1, x.shape[0] + 1):
        state.extend(x[n - 1])
        assert state.n_samples == n
        for tau in TAUS:  # every readout, each reading its own front end
            np.testing.assert_array_equal(state.predict_proba(tau),
                                          model.predict_proba([x[:n]], tau=tau)[0])
    assert state.n_restarts == 0
    # spike times are kept only by the front ends whose readouts need them
    timed = [c["descriptor"] in ("windowed", "nhnf-no-tail") for c in model.choices_]
    if len(state._fronts) == 1:
        timed = [any(timed)]
    assert [f.record_spikes for f in state._fronts] == timed
    state.clear()
    with pytest.raises(DataError, match="empty"):
        state.predict_proba(1.0)
    state.extend(x[0])
    np.testing.assert_array_equal(state.predict_proba(TAUS[0]),
                                  model.predict_proba([x[:1]], tau=TAUS[0])[0])
    with pytest.raises(DataError, match="channels but the model was fitted on"):
        state.extend(np.zeros(3))
