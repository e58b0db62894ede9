"""A short soak of the live loop (benchmarks/live_soak.py) on loopback: simulated streams
with every fault of the schedule, replayed faster than real time through `LiveLoop`; its
decisions equal the offline streaming evaluation, none comes from stale data, resident
memory stays flat, and the checks fail when the decisions, the rows or the memory do not
hold."""

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"

# One fault cycle of 4 simulated minutes at 10×: about 25 s of replay.
MINUTES, SPEED = 4.0, 10.0
# Over the minute or so after the loop's latency history is full, one allocator step
# (256 KiB) reads as several MiB per hour: the short run's resolution, not the soak's.
SHORT_RUN_BOUND_MIB_PER_H = 40.0


@pytest.fixture(scope="module")
def soak():
    """The soak module, importable by name (its replay child is spawned from it)."""
    sys.path.insert(0, str(BENCHMARKS))
    try:
        import live_soak

        yield live_soak
    finally:
        sys.path.remove(str(BENCHMARKS))


@pytest.fixture(scope="module")
def window_model(training_data):
    from cttm.models.prefix_lr import PrefixLogisticClassifier
    from cttm.stream.training import fit_window_model

    model, spec, _ = fit_window_model(PrefixLogisticClassifier(), training_data.recordings,
                                      training_data.annotations, window_samples=10,
                                      hop_samples=1, train_hop_samples=5, method="prefix-lr")
    return model, spec


@pytest.fixture(scope="module")
def short_soak(pylsl_loopback, soak, window_model):
    model, spec = window_model
    return soak.replay_through_loop(model, spec, duration_s=MINUTES * 60,
                                    cycle_s=MINUTES * 60, speed=SPEED, rss_every_s=0.25)


class _Nudged:
    """The model with P(give) moved by 1e-6: what a loop that diverged would decide."""

    def __init__(self, model):
        self.model = model

    def predict_proba(self, X, tau=None):
        p = self.model.predict_proba(X, tau=tau).copy()
        return p + np.array([-1e-6, 1e-6])


@pytest.mark.slow
def test_a_short_soak_with_every_fault_decides_as_offline_without_stale_data(
        short_soak, soak, window_model):
    model, _ = window_model
    report = soak.soak_report(short_soak, model,
                              slope_bound_mib_per_h=SHORT_RUN_BOUND_MIB_PER_H)
    assert report["failures"] == [], report["failures"]
    kinds = {f.kind for f in short_soak.data.faults}
    assert kinds == {"nan", "stream_dropout", "all_dropout", "clock_jump", "rate_change"}
    rows, decisions = report["rows"], report["decisions"]
    assert rows["seen"] >= rows["expected"] > 0 and rows["missing"] == 0
    assert rows["invalid"] > 0  # the dropout, NaN bursts and rate change were flagged
    assert decisions["live"] == decisions["offline"] > 5 and decisions["max_abs_dp"] == 0.0
    assert decisions["received_on_lsl"] == decisions["live"]
    assert report["decisions_on_received_rows"]["offline"] == decisions["live"]
    assert report["stale_decisions"] == 0
    reported, wanted = report["notes"]["reported"], report["notes"]["expected_at_least"]
    assert wanted["grid restarted"] == 2 and reported["grid restarted"] == 2
    assert all(reported[k] >= v for k, v in wanted.items() if k != "clock back")
    rss = report["rss_mib"]
    assert rss["samples"] > 20 and math.isfinite(rss["slope_per_stream_hour"])
    assert rss["slope_from_stream_s"] < MINUTES * 60
    latency = report["latency_row_to_push"]
    assert latency["n"] > 1000 and latency["p50_ms"] > 0


@pytest.mark.slow
def test_the_soak_fails_when_decisions_rows_staleness_or_memory_do_not_hold(
        short_soak, soak, window_model):
    model, spec = window_model
    bound = SHORT_RUN_BOUND_MIB_PER_H
    # A model whose P(give) differs by 1e-6: every decision differs from the offline one.
    nudged = soak.soak_report(short_soak, _Nudged(model), slope_bound_mib_per_h=bound)
    for what in ("the recording", "the rows as received"):
        assert any(f.startswith(f"decisions against {what}:") for f in nudged["failures"])
    assert nudged["decisions"]["differ"] + nudged["decisions"]["only_live"] > 0

    tap, grid = short_soak.tap, short_soak.grid
    # A row the loop never got.
    k = int(np.flatnonzero(grid.present & (tap.seen == 1))[len(tap.seen) // 3])
    tap.seen[k] = 0
    try:
        dropped = soak.soak_report(short_soak, model, slope_bound_mib_per_h=bound)
    finally:
        tap.seen[k] = 1
    assert "grid: 1 rows missing" in dropped["failures"]

    # A decision the loop would have made in the middle of the single-stream dropout.
    stale_k = int(np.flatnonzero(grid.present & ~grid.fresh)[spec.window_samples])
    i = tap.n_decisions
    tap.dec_k[i], tap.dec_label[i], tap.dec_p[i], tap.dec_n[i] = stale_k, 1, 0.9, 10
    tap.n_decisions += 1
    try:
        stale = soak.soak_report(short_soak, model, slope_bound_mib_per_h=bound)
    finally:
        tap.n_decisions -= 1
    assert stale["stale_decisions"] == 1 and stale["stale_at"] == [stale_k]
    assert "1 decisions from stale data" in stale["failures"]

    # Resident memory growing by 100 MiB per stream hour.
    ramp = short_soak.rss.copy()
    ramp[:, 1] = ramp[0, 1] + 100.0 * 1024 * ramp[:, 0] / 3600.0
    growing = soak.soak_report(dataclasses.replace(short_soak, rss=ramp), model,
                               slope_bound_mib_per_h=bound)
    assert any(f.startswith("memory:") for f in growing["failures"])
    assert growing["rss_mib"]["slope_per_stream_hour"] == pytest.approx(100.0, rel=1e-6)
