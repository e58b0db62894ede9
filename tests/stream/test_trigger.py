"""Continuous triggering: the policy's hysteresis and refractory period, the threshold
chosen on training subjects only, its round trip through model files and `cttm live`, the
floors of the operating curve, determinism."""

import dataclasses
import math

import numpy as np
import pytest

from cttm.data.segment import Annotations, Recording
from cttm.stream.online import Trace, decisions_from_trace, score_decisions, stream_recording
from cttm.stream.predictor import StreamingSpec, TriggerPolicy
from cttm.stream.trigger import (
    OperatingGoal,
    bootstrap_online,
    choose_threshold,
    continuous_policy,
    floor_points,
    mode_policy,
)

RATE = 20.0


class _EchoModel:
    """P(give) = the first channel of the window's last sample: a hand-made P sequence."""

    def predict_proba(self, X, tau=1.0):
        p = np.array([float(np.asarray(x)[-1, 0]) for x in X])
        return np.column_stack([1.0 - p, p])


def _spec(policy):
    return StreamingSpec(mode="window", channel_names=("p",), sample_rate_hz=RATE,
                         policy=policy, window_samples=1, hop_samples=1)


def _decision_times(p, policy):
    """Decisions on P(give) sequence `p` (one value per 1/20 s), offline and streamed."""
    p = np.asarray(p, dtype=float)
    times = np.arange(p.size) / RATE
    spec = _spec(policy)
    offline = [d.time_s for d in decisions_from_trace(
        Trace(times, p, np.zeros(p.size, dtype=np.int64)), spec)]
    rec = Recording(signals=p[:, None], channel_names=("p",), sample_rate_hz=RATE,
                    subject="S", trial=1)
    _trace, streamed = stream_recording(_EchoModel(), spec, rec)
    assert [d.time_s for d in streamed] == offline  # the predictor keeps the same rule
    return [round(t * RATE) for t in offline]


def _seq(*parts):
    return np.concatenate([np.full(n, v) for v, n in parts])


def test_hysteresis_needs_p_to_fall_below_the_rearm_level_before_a_second_decision():
    policy = TriggerPolicy(threshold=0.8, min_samples=1, holdoff_s=0.0, rearm_fraction=0.5)
    # above → dips to 0.6 (above 0.4: not re-armed) → above again: one decision
    assert _decision_times(_seq((0.1, 5), (0.9, 5), (0.6, 5), (0.9, 5)), policy) == [5]
    # dips to 0.3 (below 0.4): re-armed, so the next rise is a decision
    assert _decision_times(_seq((0.1, 5), (0.9, 5), (0.3, 5), (0.9, 5)), policy) == [5, 15]
    # without hysteresis (and no refractory period) every sample above fires
    plain = dataclasses.replace(policy, rearm_fraction=None)
    assert _decision_times(_seq((0.1, 2), (0.9, 3)), plain) == [2, 3, 4]


def test_the_refractory_period_blocks_decisions_even_after_rearming():
    policy = TriggerPolicy(threshold=0.8, min_samples=1, holdoff_s=1.0, rearm_fraction=0.5)
    # re-armed after 0.25 s but the next rise comes 0.5 s after the decision: blocked;
    # it stays above, so the decision comes when the 1 s has passed (sample 5 + 20)
    p = _seq((0.1, 5), (0.9, 5), (0.1, 5), (0.9, 30))
    assert _decision_times(p, policy) == [5, 25]
    # continuous mode's own policy: 3 s refractory, re-arm below half the threshold
    cont = continuous_policy(0.8)
    assert (cont.holdoff_s, cont.rearm_fraction) == (3.0, 0.5)
    cont = dataclasses.replace(cont, min_samples=1)  # the hand-made model's window is 1
    assert _decision_times(p, cont) == [5]  # 25 falls inside the 3 s
    assert _decision_times(_seq((0.9, 1), (0.1, 60), (0.9, 1)), cont) == [0, 61]


def test_nan_neither_fires_nor_rearms():
    policy = TriggerPolicy(threshold=0.8, min_samples=1, holdoff_s=0.0, rearm_fraction=0.5)
    p = _seq((0.9, 2), (math.nan, 3), (0.9, 2))
    assert _decision_times(p, policy) == [0]


def _timeline():
    """10 s at 20 Hz: keep [1, 2), give [2, 3.5), keep [5, 6), give [6, 7.5)."""
    rec = Recording(signals=np.zeros((200, 1)), channel_names=("x",), sample_rate_hz=RATE,
                    subject="S", trial=1)
    ann = Annotations(onset_s=np.array([1.0, 2.0, 5.0, 6.0]),
                      duration_s=np.array([1.0, 1.5, 1.0, 1.5]),
                      label=np.array(["keep", "give", "keep", "give"]), source="hand-made")
    return rec, ann


def test_floors_on_a_hand_made_timeline():
    rec, ann = _timeline()
    rows = {r["floor"]: r for r in floor_points([rec], [ann], periods_s=(2.0, 20.0))}
    outside_min = 7.0 / 60.0  # 10 s minus the two 1.5 s requests
    onsets = rows["onsets"]  # decisions at 1, 2, 5, 6 s
    assert onsets["detection_rate"] == 1.0 and onsets["median_lead_time_s"] == 1.5
    assert onsets["n_false"] == 2
    assert onsets["false_per_min"] == pytest.approx(2 / outside_min)
    every2 = rows["every 2 s"]  # 0, 2, 4, 6, 8 s: 2 and 6 inside the requests
    assert every2["n_detected"] == 2 and every2["n_false"] == 3
    assert every2["median_lead_time_s"] == pytest.approx(1.5)
    every20 = rows["every 20 s"]  # only 0 s: false, nothing detected
    assert every20["n_detected"] == 0 and every20["n_false"] == 1
    never = rows["never"]
    assert never["detection_rate"] == 0.0 and never["false_per_min"] == 0.0


def test_choose_threshold_meets_the_goal_or_takes_the_fewest_false():
    rows = [{"threshold": 0.5, "detection_rate": 0.9, "median_lead_time_s": 1.0,
             "false_per_min": 5.0},
            {"threshold": 0.8, "detection_rate": 0.8, "median_lead_time_s": 1.0,
             "false_per_min": 0.9},
            {"threshold": 0.9, "detection_rate": 0.8, "median_lead_time_s": 1.2,
             "false_per_min": 0.5},
            {"threshold": 0.99, "detection_rate": 0.3, "median_lead_time_s": 0.5,
             "false_per_min": 0.1}]
    # most detected within 1 / min; the tie goes to the longer lead
    assert choose_threshold(rows, OperatingGoal(max_false_per_min=1.0))["threshold"] == 0.9
    assert choose_threshold(rows, OperatingGoal(max_false_per_min=10))["threshold"] == 0.5
    # nothing meets 0.01 / min: the fewest false decisions
    assert choose_threshold(rows, OperatingGoal(max_false_per_min=0.01))["threshold"] == 0.99


def test_mode_policy_defaults_and_overrides():
    assert mode_policy("window") == continuous_policy(0.5)
    assert mode_policy("event") == TriggerPolicy()
    assert mode_policy("window", rearm_fraction=-1).rearm_fraction is None
    assert mode_policy("window", threshold=0.7, holdoff_s=1.0).holdoff_s == 1.0


def test_bootstrap_intervals_hold_the_estimate_and_repeat_with_the_seed():
    rec, ann = _timeline()
    scores = []
    for k, subject in enumerate("ABCD"):
        d = [] if k == 0 else [type("D", (), {"time_s": t})() for t in (2.0 + 0.1 * k, 5.5)]
        s = score_decisions(d, rec, ann)
        s.update(subject=subject, startup_s=0.05 * k, first_give_s=math.nan)
        scores.append(s)
    a = bootstrap_online(scores, n_boot=500, seed=1)
    assert a == bootstrap_online(scores, n_boot=500, seed=1)
    lo, hi = a["detection_rate"]
    assert lo <= 3 / 8 <= hi and lo < hi  # 3 of 8 requests detected, pooled
    lo, hi = a["false_per_min"]
    assert lo <= 3 / (4 * 7 / 60) <= hi


# -- the threshold is chosen on the training subjects only -------------------------------

def _small_data(seed=0):
    from cttm.data.synthetic import SimulatorConfig, simulate

    ds = simulate(SimulatorConfig(n_subjects=3, n_trials=1, requests_per_trial=6,
                                  requests_spread=1), seed=seed)
    return list(ds.recordings), list(ds.annotations)


def _run(recs, anns, seed=0, n_jobs=1):
    from cttm.models.prefix_lr import PrefixLogisticClassifier
    from cttm.stream.evaluate import evaluate_online

    return evaluate_online(recs, anns, lambda: PrefixLogisticClassifier(random_state=seed),
                           mode="window", method="prefix-lr", policy=mode_policy("window"),
                           goal=OperatingGoal(max_false_per_min=1.0), train_hop_samples=10,
                           n_boot=200, seed=seed, n_jobs=n_jobs)


@pytest.fixture(scope="module")
def small_run():
    recs, anns = _small_data()
    return recs, anns, _run(recs, anns)


def test_the_chosen_threshold_does_not_depend_on_the_held_out_subject(small_run):
    recs, anns, before = small_run
    rng = np.random.default_rng(7)
    # P03's recording replaced by other data; P01's and P02's untouched
    changed = [Recording(signals=r.signals[::-1] + rng.normal(0, 1, r.signals.shape)
                         * r.signals.std(axis=0), channel_names=r.channel_names,
                         sample_rate_hz=r.sample_rate_hz, subject=r.subject, trial=r.trial)
               if r.subject == "P03" else r for r in recs]
    after = _run(changed, anns)
    fold = {f["held_out"]: f for f in before["folds"]}
    fold_after = {f["held_out"]: f for f in after["folds"]}
    assert fold_after["P03"]["threshold"] == fold["P03"]["threshold"]
    assert fold_after["P03"]["selection"] == fold["P03"]["selection"]
    # the check has teeth: a fold that trains on P03 sees the change in its inner runs
    assert fold_after["P01"]["selection"]["inner"] != fold["P01"]["selection"]["inner"]
    assert fold["P03"]["selection"]["inner_subjects"] == ["P01", "P02"]


def test_online_evaluation_is_deterministic_given_the_seed_and_folds_in_parallel(small_run):
    recs, anns, first = small_run
    again = _run(recs, anns, n_jobs=2)  # outer folds in two worker processes
    assert [f["held_out"] for f in again["folds"]] == ["P01", "P02", "P03"]
    for key in ("at_default", "folds", "sweep", "requests"):
        assert again[key] == first[key] or _nan_equal(again[key], first[key])


def _nan_equal(a, b):
    import json

    return json.dumps(a, sort_keys=True, default=str) == json.dumps(b, sort_keys=True,
                                                                    default=str)


# -- the stored threshold: model file, --threshold, live.toml -----------------------------

def test_the_chosen_policy_round_trips_and_threshold_overrides_it(lr_window_model, tmp_path):
    from cttm.cli.live import _live_policy, _live_settings
    from cttm.stream.modelfile import load_streaming_model, save_streaming_model

    model, spec = lr_window_model
    chosen = dataclasses.replace(continuous_policy(0.93), selection={
        "max_false_per_min": 1.0, "inner": {"threshold": 0.93, "false_per_min": 0.8}})
    path = save_streaming_model(model, spec.with_policy(chosen), tmp_path / "w.cttm.npz")
    _, loaded, _ = load_streaming_model(path)
    assert loaded.policy == chosen and loaded.policy.selection == chosen.selection
    assert loaded.policy.rearm_fraction == 0.5 and loaded.policy.holdoff_s == 3.0
    from cttm.deploy import streaming_lines

    card = "\n".join(streaming_lines({"spec": loaded.to_dict()}))
    assert "none until P(give) < 0.465" in card and "at most 1.000 false gives" in card
    # no flag: the stored policy, unchanged
    kept = _live_policy(loaded, _live_settings(None, {}))
    assert kept.policy == chosen and kept.policy.selection is not None
    # --threshold: that threshold, the rest of the policy kept, the choice dropped
    flag = _live_policy(loaded, _live_settings(None, {"threshold": 0.6}))
    assert flag.policy.threshold == 0.6 and flag.policy.rearm_fraction == 0.5
    assert flag.policy.holdoff_s == 3.0 and flag.policy.selection is None
    # live.toml, and a flag over it
    toml = tmp_path / "live.toml"
    toml.write_text('threshold = 0.7\n', encoding="utf-8")
    assert _live_policy(loaded, _live_settings(toml, {})).policy.threshold == 0.7
    assert _live_policy(loaded, _live_settings(toml, {"threshold": 0.55})).policy.threshold \
        == 0.55


def test_train_live_stores_the_threshold_it_chose_on_held_out_training_subjects(tmp_path):
    from typer.testing import CliRunner

    from cttm.cli import app
    from cttm.stream.modelfile import load_streaming_model

    out = tmp_path / "w.cttm.npz"
    result = CliRunner().invoke(app, ["train-live", "synthetic", "--method", "prefix-lr",
                                      "--mode", "window", "--subjects", "3", "--train-hop",
                                      "20", "--max-false-per-min", "2", "--out", str(out)])
    assert result.exit_code == 0, result.output
    _, spec, _ = load_streaming_model(out)
    chosen = spec.policy.selection
    assert chosen["inner_subjects"] == ["P01", "P02", "P03"] and chosen["inner_folds"] == 3
    assert chosen["max_false_per_min"] == 2.0
    assert spec.policy.threshold == chosen["inner"]["threshold"]
    assert (spec.policy.holdoff_s, spec.policy.rearm_fraction) == (3.0, 0.5)
    assert "chosen for ≤ 2 false gives / min" in result.output
