"""StreamingPredictor: the model's own P(give) of every prefix, bit for bit; its policy."""

import math

import numpy as np
import pytest

from cttm.data.segment import segment
from cttm.exceptions import ConfigError, DataError
from cttm.stream.online import (
    decisions_from_trace,
    event_windows,
    probability_trace,
    stream_recording,
)
from cttm.stream.predictor import (
    NO_DECISION,
    StreamingPredictor,
    StreamingSpec,
    TriggerPolicy,
    tau_schedule,
)


def _offline_event_proba(model, spec, rec, ann, *, batched):
    """P(give) of the offline events' prefixes X_k[:n], from the model directly."""
    events, _ = segment(rec, ann, max_samples=spec.max_samples)
    expected = {}
    for n in range(1, spec.max_samples + 1):
        ks = [k for k, x in enumerate(events.X) if x.shape[0] >= n]
        if not ks:
            continue
        if batched:
            proba = model.predict_proba([events.X[k][:n] for k in ks], tau=spec.tau_at(n))[:, 1]
        else:
            proba = [model.predict_proba([events.X[k][:n]], tau=spec.tau_at(n))[0, 1]
                     for k in ks]
        for k, value in zip(ks, proba, strict=True):
            expected[(k, n)] = value
    return events, expected


def _streamed_by_event(trace, rec, ann):
    out = {}
    for k, ev in enumerate(event_windows(rec, ann)):
        for i in range(ev.start, ev.stop):
            if np.isfinite(trace.p_give[i]):
                out[(k, i - ev.start + 1)] = trace.p_give[i]
    return out


@pytest.mark.parametrize("which", ["cttm_event_model", "lr_event_model"])
def test_streamed_p_give_equals_the_offline_prediction_of_each_prefix_bit_for_bit(
        which, request, held_out_trial):
    model, spec = request.getfixturevalue(which)
    rec, ann = held_out_trial
    # Nothing decides, so that every prefix of every event is predicted.
    spec = spec.with_policy(TriggerPolicy(threshold=1.0, min_samples=100))
    trace, decisions = stream_recording(model, spec, rec, ann)
    assert decisions == []
    streamed = _streamed_by_event(trace, rec, ann)
    events, expected = _offline_event_proba(model, spec, rec, ann, batched=False)
    assert len(events) >= 3 and set(streamed) == set(expected)
    for key, value in expected.items():
        assert streamed[key] == value, key  # bit for bit
    # The batched trace the sweep uses: identical for CTTM, within a few ulp otherwise.
    batched = probability_trace(model, spec, rec, ann)
    if which == "cttm_event_model":
        np.testing.assert_array_equal(batched.p_give, trace.p_give)
    else:
        np.testing.assert_allclose(batched.p_give, trace.p_give, rtol=0, atol=1e-14)
        np.testing.assert_array_equal(np.isnan(batched.p_give), np.isnan(trace.p_give))


def test_window_mode_predicts_the_last_w_samples_after_every_hop(lr_window_model,
                                                                 held_out_trial):
    model, spec = lr_window_model
    rec, _ = held_out_trial
    trace, _ = stream_recording(model, spec, rec)
    W, hop = spec.window_samples, spec.hop_samples
    ends = np.flatnonzero(np.isfinite(trace.p_give))
    assert ends.tolist() == list(range(W - 1, rec.n_samples, hop))
    for e in ends[:15]:
        value = model.predict_proba([rec.signals[e - W + 1:e + 1]], tau=1.0)[0, 1]
        assert trace.p_give[e] == value


class _ByLength:
    """A stand-in estimator whose P(give) is a known function of the prefix (policy tests)."""

    def __init__(self, p_of_n):
        self.p_of_n = p_of_n

    def predict_proba(self, X, tau=None):
        p = np.array([self.p_of_n(len(x), x) for x in X])
        return np.column_stack([1 - p, p])


def _spec(mode="event", **policy):
    common = dict(channel_names=("a", "b"), sample_rate_hz=20.0,
                  policy=TriggerPolicy(**policy))
    if mode == "event":
        return StreamingSpec(mode="event", max_samples=10, taus=(0.5, 1.0),
                             tau_for_n=(0.5,) * 5 + (1.0,) * 5, **common)
    return StreamingSpec(mode="window", window_samples=4, hop_samples=1, **common)


def test_event_mode_decides_once_at_the_first_sample_over_threshold_after_min_samples():
    pred = StreamingPredictor(_ByLength(lambda n, x: 0.1 * n), _spec(threshold=0.3,
                                                                     min_samples=4))
    t = np.arange(20) / 20.0
    X = np.zeros((20, 2))
    assert pred.update(X[:2], t[:2]) == []  # no onset yet: nothing predicted
    assert np.isnan(pred.probabilities).all()
    pred.onset(t[2])
    decisions = pred.update(X[2:], t[2:])
    assert [(d.n_samples, d.time_s) for d in decisions] == [(4, t[5])]
    assert decisions[0].marker() == f"give p=0.40 n=4 onset={t[2]:.6f}"
    # After the decision the event is not predicted further.
    assert np.isnan(pred.probabilities[4:]).all()


def test_a_late_onset_takes_the_samples_already_held():
    pred = StreamingPredictor(_ByLength(lambda n, x: 0.1 * n), _spec(threshold=0.25))
    t = np.arange(6) / 20.0
    pred.update(np.zeros((6, 2)), t)
    decisions = pred.onset(t[3])  # the marker arrived after samples 3..5
    assert [d.n_samples for d in decisions] == [3] and decisions[0].time_s == t[5]


def test_invalid_data_ends_the_event_and_the_next_onset_recovers():
    pred = StreamingPredictor(_ByLength(lambda n, x: 0.1 * n), _spec(threshold=0.35))
    t = np.arange(12) / 20.0
    X = np.zeros((12, 2))
    X[2, 1] = np.nan
    pred.onset(t[0])
    assert pred.update(X[:6], t[:6]) == []
    assert np.isnan(pred.probabilities[2:]).all() and "dropped" in pred.status
    pred.onset(t[6])
    assert [d.n_samples for d in pred.update(X[6:], t[6:])] == [4]
    # A flagged (stale) sample counts as invalid too.
    pred.onset(t[11] + 0.05)
    assert pred.update(np.zeros((1, 2)), [t[11] + 0.05], valid=[False]) == []


def test_window_mode_hold_off_and_no_window_over_invalid_samples():
    pred = StreamingPredictor(_ByLength(lambda n, x: 0.9), _spec("window", threshold=0.5,
                                                                 holdoff_s=0.5))
    t = np.arange(40) / 20.0
    X = np.zeros((40, 2))
    X[20, 0] = np.inf
    decisions = pred.update(X, t)
    times = [d.time_s for d in decisions]
    assert times[0] == t[3]  # the first full window
    assert np.all(np.diff(times) >= 0.5 - 1e-9)
    assert np.isnan(pred.probabilities[20:24]).all()  # windows holding sample 20
    assert np.isfinite(pred.probabilities[24])


def test_decisions_from_a_trace_are_the_predictors_decisions(lr_event_model, held_out_trial):
    model, spec = lr_event_model
    rec, ann = held_out_trial
    for threshold in (0.3, 0.5, 0.8):
        s = spec.with_policy(TriggerPolicy(threshold=threshold, min_samples=3))
        _trace, live = stream_recording(model, s, rec, ann)
        full = probability_trace(model, s.with_policy(TriggerPolicy(threshold=1.0)), rec, ann)
        offline = decisions_from_trace(full, s)
        assert [(d.time_s, d.n_samples) for d in offline] == [(d.time_s, d.n_samples)
                                                              for d in live]


def test_spec_round_trips_and_rejects_bad_settings():
    spec = _spec(threshold=0.7, min_samples=3, holdoff_s=1.5)
    assert StreamingSpec.from_dict(spec.to_dict()) == spec
    with pytest.raises(ConfigError, match="'threshold' parameter must be in"):
        TriggerPolicy(threshold=1.5)
    with pytest.raises(ConfigError, match="no readout"):
        StreamingSpec(mode="event", channel_names=("a",), sample_rate_hz=20.0, max_samples=2,
                      taus=(1.0,), tau_for_n=(0.5, 1.0))
    with pytest.raises(ConfigError, match="window_samples"):
        StreamingSpec(mode="window", channel_names=("a",), sample_rate_hz=20.0,
                      window_samples=50)
    pred = StreamingPredictor(_ByLength(lambda n, x: 0.5), spec)
    with pytest.raises(DataError, match=r"shape \(k, 2\)"):
        pred.update(np.zeros((3, 5)), [0, 1, 2])


def test_tau_schedule_follows_the_training_lengths():
    # Events of 20 samples: n = 5 is τ = 0.25 of them, n = 20 is τ = 1.
    taus = tau_schedule([20, 20, 20], (0.25, 0.5, 0.75, 1.0), 20)
    assert taus[4] == 0.25 and taus[9] == 0.5 and taus[14] == 0.75 and taus[19] == 1.0
    assert list(taus) == sorted(taus)
    assert not math.isnan(sum(taus))


def _by_values():
    """P(give) from the prefix's values (the mean of its first channel, squashed)."""
    return _ByLength(lambda n, x: float(1 / (1 + np.exp(-x[:, 0].mean()))))


@pytest.mark.parametrize("mode", ["window", "event"])
def test_a_caller_that_reuses_its_sample_buffer_gets_the_same_p_give(mode):
    """Before: the predictor kept views of the caller's arrays, so a caller that refilled
    one buffer changed the samples it held; P(give) was wrong from the second sample on."""
    rng = np.random.default_rng(0)
    t = np.arange(12) / 20.0
    X = rng.normal(size=(12, 2))
    spec = _spec(mode, threshold=1.0)
    whole = StreamingPredictor(_by_values(), spec)
    reused = StreamingPredictor(_by_values(), spec)
    stepped = StreamingPredictor(_by_values(), spec)
    if mode == "event":
        for pred in (whole, reused, stepped):
            pred.onset(t[0])
    whole.update(X, t)
    buffer = np.empty((1, 2))
    got, by_step = [], []
    for i in range(t.size):
        buffer[:] = X[i]
        reused.update(buffer, t[i:i + 1])
        got.append(reused.probabilities[0])
        by_step.append(stepped.step(buffer[0], float(t[i]))[0])
    np.testing.assert_array_equal(got, whole.probabilities)
    np.testing.assert_array_equal(by_step, whole.probabilities)
    assert np.isfinite(whole.probabilities).sum() >= 9


def test_window_mode_refuses_a_min_samples_it_could_never_reach():
    """Before: min_samples above the window length was accepted and never decided."""
    with pytest.raises(ConfigError) as info:
        _spec("window", min_samples=6)
    assert "min_samples" in str(info.value) and "6" in str(info.value) and \
        "4" in str(info.value)
    spec = _spec("window", min_samples=4)  # the window itself: allowed
    with pytest.raises(ConfigError, match=r"min_samples.*6.*4"):
        spec.with_policy(TriggerPolicy(min_samples=6))
    pred = StreamingPredictor(_ByLength(lambda n, x: 0.9), spec)
    assert pred.update(np.zeros((4, 2)), np.arange(4) / 20.0)


def test_an_event_that_ends_without_a_give_is_reported_as_keep_or_none():
    """Before: an event that ended without a give left no trace on the decisions stream."""
    pred = StreamingPredictor(_ByLength(lambda n, x: 0.1 * n), _spec(threshold=0.9))
    t = np.arange(30) / 20.0
    X = np.zeros((30, 2))
    pred.onset(t[0])
    pred.end(t[5])
    assert pred.update(X[:6], t[:6]) == []
    (keep,) = pred.take_event_ends()
    assert (keep.label, keep.n_samples, keep.time_s, keep.onset_s) == (0, 5, t[5], t[0])
    assert keep.p_give == pytest.approx(0.5)
    assert keep.marker() == f"keep p=0.50 n=5 onset={t[0]:.6f}"
    assert pred.take_event_ends() == []  # taken once
    # the next onset ends an open event; stale data leave nothing to decide on
    pred.onset(t[6])
    pred.update(X[6:8], t[6:8])
    pred.onset(t[8])
    pred.update(X[8:9], t[8:9], valid=[False])
    first, second = pred.take_event_ends()
    assert (first.label, first.n_samples, first.time_s) == (0, 2, t[8])
    assert (second.label, second.n_samples, second.time_s) == (NO_DECISION, 0, t[8])
    assert np.isnan(second.p_give) and second.marker() == f"none n=0 onset={t[8]:.6f}"
    # a give closes the event's outcome: nothing more is reported at its end
    pred.onset(t[10])
    pred.end(t[25])
    assert [d.n_samples for d in pred.update(X[10:26], t[10:26])] == [9]
    assert pred.take_event_ends() == []
