"""The field's anchors: the grid rule, the aeon bridge's protocol, tslearn in-process, the
early classifiers' own decisions in results.json, no prefix leakage, clear errors.

aeon's methods run against the real .venv-aeon where it exists (`make anchors`; CI builds
it) and are skipped, saying so, where it does not; the bridge's protocol is also checked
with a fake worker and with the real worker script under this Python (whose 'versions'
task needs no aeon).
"""

import json
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

import cttm.anchors.bridge as bridge
from cttm._prefix import prefix_length, truncate_events
from cttm.anchors import (
    AEON_METHODS,
    MiniRocketRidgeClassifier,
    NonMyopicClassifier,
    TEASERClassifier,
    anchor_available,
)
from cttm.anchors._common import grid_lengths, resample, series_length, stack_series
from cttm.cli import app
from cttm.evaluation import evaluate_early
from cttm.evaluation.results import build_results
from cttm.exceptions import ConfigError, DataError, OptionalDependencyError
from cttm.experiment import check_experiment_options

TAUS = (0.3, 0.6, 1.0)
NAMES = ["a", "b", "c"]
AEON_HERE = all(anchor_available(m) for m in AEON_METHODS)
needs_aeon = pytest.mark.skipif(not AEON_HERE, reason="the aeon anchors need .venv-aeon: "
                                                      "make anchors")


def _events(seed=0, n_subjects=3, per=12, lengths=(8, 16)):
    rng = np.random.default_rng(seed)
    X, y, g = [], [], []
    for s in range(n_subjects):
        for i in range(per):
            label = i % 2
            L = int(rng.integers(*lengths))
            x = rng.normal(size=(L, 3))
            x[:, 1] += 2.0 * label * np.linspace(0, 1, L)
            X.append(x)
            y.append(label)
            g.append(f"S{s}")
    return X, np.array(y), np.array(g)


# -- the grid ------------------------------------------------------------------------------
@pytest.mark.parametrize("L", [1, 5, 9, 20, 39])
@pytest.mark.parametrize("Q", [9, 30, 39, 90])
def test_the_first_m_tau_grid_points_of_an_event_read_only_its_tau_prefix(L, Q):
    event = np.arange(L, dtype=np.float64)[:, None]  # each value is its sample index
    whole = resample(event, Q)[:, 0]
    assert np.all(np.diff(whole) >= 0) and set(whole.tolist()) <= set(range(L))
    if Q >= L:  # no sample is skipped
        assert set(whole.tolist()) == set(range(L))
    for tau in np.arange(1, 11) / 10:
        m = prefix_length(Q, tau)
        assert whole[:m].max() < prefix_length(L, tau)
        # the cut prefix on m points reads its own samples only, as a grid of its own
        prefix = resample(event[:prefix_length(L, tau)], m)[:, 0]
        assert prefix.max() < prefix_length(L, tau) and prefix[0] == 0


def test_events_of_q_samples_are_their_own_grid_and_shapes_are_channels_first():
    X = [np.arange(12.0).reshape(4, 3), np.ones((4, 3))]
    np.testing.assert_array_equal(stack_series(X, 4, channels_first=False), np.stack(X))
    assert stack_series(X, 4).shape == (2, 3, 4)
    assert grid_lengths((0.1, 0.5, 1.0), 30).tolist() == [3, 15, 30]


def test_the_grid_length_grows_so_the_first_tau_has_enough_points():
    assert series_length(None, [9, 9], np.array([0.1, 1.0]), min_points=3) == 30
    assert series_length(None, [39, 20], np.array([0.1, 1.0]), min_points=3) == 39
    with pytest.raises(ConfigError, match=r"'n_timepoints' parameter \(10\) gives τ = 0.1 "
                                          r"only 1 point\(s\); this method needs 3"):
        series_length(10, [9], np.array([0.1, 1.0]), min_points=3)
    with pytest.raises(ConfigError, match="'n_timepoints' parameter must be an int >= 1"):
        series_length(0, [9], np.array([1.0]))


# -- the bridge ----------------------------------------------------------------------------
FAKE_WORKER = '''
import json, sys
from pathlib import Path
import numpy as np
root = Path(sys.argv[1])
request = json.loads((root / "request.json").read_text())
task = request["task"]
if task == "crash":
    sys.exit(3)
if task == "killed":
    import os, signal
    os.kill(os.getpid(), signal.SIGTERM)
with np.load(root / "input.npz", allow_pickle=False) as data:
    arrays = {k: data[k] for k in data.files}
if task == "fail":
    (root / "response.json").write_text(json.dumps(
        {"protocol": 1, "ok": False, "error_type": "ValueError", "error": "no give events"}))
    sys.exit(1)
np.savez(root / "output.npz", doubled=2 * arrays["x"],
         offset=arrays["x"] + request["params"]["offset"])
(root / "response.json").write_text(json.dumps(
    {"protocol": 1, "ok": True, "versions": {"aeon": "fake"}, "seen": sorted(arrays)}))
'''


@pytest.fixture
def fake_worker(tmp_path, monkeypatch):
    path = tmp_path / "worker.py"
    path.write_text(FAKE_WORKER, encoding="utf-8")
    monkeypatch.setattr(bridge, "WORKER", path)
    return sys.executable


def test_arrays_cross_the_boundary_as_npz_and_come_back(fake_worker):
    x = np.arange(6, dtype=np.float32).reshape(2, 3)
    out, response = bridge.run_task("double", {"offset": 1.5}, {"x": x}, python=fake_worker)
    np.testing.assert_array_equal(out["doubled"], 2 * x)
    assert out["doubled"].dtype == np.float32
    np.testing.assert_array_equal(out["offset"], x + 1.5)
    assert response["ok"] and response["seen"] == ["x"] and response["versions"]["aeon"] == "fake"


def test_a_worker_failure_or_crash_is_one_clear_error(fake_worker):
    with pytest.raises(DataError, match=r"aeon worker \(task 'fail'\) failed: ValueError: no "
                                        r"give events"):
        bridge.run_task("fail", {}, {"x": np.zeros(1)}, python=fake_worker)
    with pytest.raises(DataError, match=r"exited with status 3 without a response.*make "
                                        r"anchors"):
        bridge.run_task("crash", {}, {"x": np.zeros(1)}, python=fake_worker)
    # a worker stopped by a signal is said to be, not to lack aeon
    with pytest.raises(DataError, match=r"\(task 'killed'\) was stopped by signal 15"):
        bridge.run_task("killed", {}, {"x": np.zeros(1)}, python=fake_worker)


def test_an_environment_without_aeon_says_to_rebuild_it():
    # the real worker under this Python, which has no aeon: a task that needs it
    with pytest.raises(OptionalDependencyError, match=r"cannot import what the worker needs "
                                                      r"\(No module named 'aeon'\)\. Rebuild "
                                                      r"it: rm -rf .venv-aeon && make anchors"):
        bridge.run_task("teaser", {}, {}, python=sys.executable)


def test_only_numbers_cross_the_boundary(fake_worker):
    with pytest.raises(ConfigError, match=r"array 'x' sent to the aeon worker has dtype "
                                          r"object; only numbers cross"):
        bridge.run_task("double", {}, {"x": np.array([{"a": 1}], dtype=object)},
                        python=fake_worker)


def test_the_real_worker_script_speaks_the_protocol_and_refuses_unknown_tasks():
    # the 'versions' task imports no aeon, so the worker runs under this Python too
    _, response = bridge.run_task("versions", {}, {}, python=sys.executable)
    assert response["versions"]["numpy"] == np.__version__
    with pytest.raises(DataError, match=r"failed: ValueError: unknown task 'nothing'"):
        bridge.run_task("nothing", {}, {}, python=sys.executable)


def test_a_missing_environment_says_how_to_build_it(tmp_path, monkeypatch):
    monkeypatch.delenv(bridge.ENV_VARIABLE, raising=False)
    monkeypatch.setattr(bridge, "_candidates", lambda: [tmp_path / "none" / "python"])
    with pytest.raises(OptionalDependencyError, match=r"'minirocket' and 'teaser' run aeon in "
                                                      r"its own environment.*make anchors"):
        bridge.aeon_python()
    assert bridge.aeon_python(required=False) is None
    assert not anchor_available("teaser")
    # before any work: the experiment's checks, and the command line in one line
    with pytest.raises(OptionalDependencyError, match="make anchors"):
        check_experiment_options(methods=["prefix-lr", "minirocket"])
    result = CliRunner().invoke(app, ["evaluate", "synthetic:2x1", "--methods", "teaser",
                                      "--out", str(tmp_path / "run")])
    assert result.exit_code == 1 and "make anchors" in result.output
    assert "Traceback" not in result.output and not (tmp_path / "run" / "results.json").exists()
    monkeypatch.setenv(bridge.ENV_VARIABLE, str(tmp_path / "nope"))
    with pytest.raises(OptionalDependencyError, match=r"CTTM_AEON_PYTHON is .* not an "
                                                      r"executable Python"):
        bridge.aeon_python()


def test_cttm_train_refuses_an_anchor_with_the_reason(tmp_path):
    from cttm.deploy import train_model

    with pytest.raises(ConfigError, match=r"anchor method 'nonmyopic' cannot be saved as a "
                                          r"model file.*cttm evaluate DATASET --methods"):
        train_model("synthetic:2x1", method="nonmyopic", out=tmp_path / "m.cttm.npz")


# -- tslearn, in-process -------------------------------------------------------------------
@pytest.fixture(scope="module")
def nonmyopic():
    X, y, g = _events()
    train = g != "S2"
    model = NonMyopicClassifier(taus=TAUS, channel_names=NAMES, random_state=0).fit(
        [x for x, t in zip(X, train, strict=True) if t], y[train])
    return model, [x for x, t in zip(X, train, strict=True) if not t], y[~train]


def test_nonmyopic_rows_are_its_per_point_classifiers_on_each_prefix(nonmyopic):
    model, X_test, _ = nonmyopic
    labels, proba = model.predict_with_proba_taus(X_test, TAUS)
    assert model.n_points_ == 15  # the longest training event
    for t, tau in enumerate(TAUS):
        m = prefix_length(15, tau)
        clf = model.model_.classifiers_[m]
        cut = model.feature_extractor_.transform(truncate_events(X_test, tau))
        expected = clf.predict(stack_series(cut, m, channels_first=False))
        np.testing.assert_array_equal(labels[t], expected)
        np.testing.assert_array_equal(proba[t, :, 1], expected)  # a 1-NN's vote


def test_nonmyopic_is_deterministic_and_its_own_decisions_are_labels_and_taus(nonmyopic):
    model, X_test, _ = nonmyopic
    X, y, g = _events()
    again = NonMyopicClassifier(taus=TAUS, channel_names=NAMES, random_state=0).fit(
        [x for x, s in zip(X, g, strict=True) if s != "S2"], y[g != "S2"])
    label, when = model.own_early_decisions(X_test)
    label2, when2 = again.own_early_decisions(X_test)
    np.testing.assert_array_equal(label, label2)
    np.testing.assert_array_equal(when, when2)
    assert set(label.tolist()) <= {0, 1} and np.all((when > 0) & (when <= 1))
    # its time cost is scaled to the grid: waiting the whole event costs one error
    assert model.model_.cost_time_parameter == pytest.approx(1.0 / model.n_points_)


def test_an_own_decision_does_not_depend_on_samples_after_its_point(nonmyopic):
    model, X_test, _ = nonmyopic
    label, when = model.own_early_decisions(X_test)
    rng = np.random.default_rng(5)
    changed = []
    for x, tau in zip(X_test, when, strict=True):
        keep = prefix_length(x.shape[0], float(tau))
        z = x.copy()
        z[keep:] = rng.normal(scale=50.0, size=z[keep:].shape)
        changed.append(z)
    label2, when2 = model.own_early_decisions(changed)
    np.testing.assert_array_equal(label2, label)
    np.testing.assert_array_equal(when2, when)


def test_a_prefix_row_does_not_depend_on_samples_after_the_cut(nonmyopic):
    model, X_test, _ = nonmyopic
    labels, proba = model.predict_with_proba_taus(X_test, TAUS)
    rng = np.random.default_rng(6)
    for t, tau in enumerate(TAUS[:-1]):
        changed = []
        for x in X_test:
            z = x.copy()
            cut = prefix_length(x.shape[0], tau)
            z[cut:] = rng.normal(scale=50.0, size=z[cut:].shape)
            changed.append(z)
        again = model.predict_with_proba_taus(changed, TAUS)
        np.testing.assert_array_equal(again[0][t], labels[t])
        np.testing.assert_array_equal(again[1][t], proba[t])


def test_results_json_reports_own_decisions_beside_the_nested_ones(tmp_path):
    X, y, g = _events()
    ev = evaluate_early(NonMyopicClassifier(channel_names=NAMES, random_state=0), X, y, g,
                        taus=TAUS, method="nonmyopic")
    assert ev.has_own_decisions()
    label, when = ev.own_early_decisions()
    dataset = {"name": "t", "n_events": len(X), "n_subjects": 3,
               "counts": {"give": int(y.sum()), "keep": int((1 - y).sum())}}
    results = build_results(dataset=dataset, evaluations={"nonmyopic": ev}, config={},
                            seed=0, seconds={}, n_boot=1000, reference=None)
    block = results["early_decision_own"]["nonmyopic"]
    assert block["accuracy"] == pytest.approx(np.mean(label == y[ev.tested_index()]))
    assert block["earliness"] == pytest.approx(np.mean(when))
    acc, e = block["accuracy"], block["earliness"]
    assert block["harmonic_mean"] == pytest.approx(2 * acc * (1 - e) / (acc + 1 - e))
    low, high = block["ci"]["accuracy"]
    assert low <= acc <= high
    assert "early_decision_nested" in results and "nonmyopic" in results["early_decision_nested"]
    json.dumps(results)  # plain JSON values
    from cttm.report import write_report

    report = write_report(results, tmp_path / "report.md").read_text(encoding="utf-8")
    section = report.split("### The early classifiers' own decisions")[1]
    assert f"| nonmyopic | {acc:.3f}" in section


def test_methods_without_own_decisions_add_no_block():
    from cttm.models import PrefixLogisticClassifier

    X, y, g = _events()
    ev = evaluate_early(PrefixLogisticClassifier(random_state=0), X, y, g, taus=TAUS)
    assert not ev.has_own_decisions()
    results = build_results(dataset={"name": "t"}, evaluations={"prefix-lr": ev}, config={},
                            seed=0, seconds={}, n_boot=0)
    assert "early_decision_own" not in results


# -- aeon, in .venv-aeon ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def aeon_models():
    X, y, g = _events()
    train = g != "S2"
    X_train = [x for x, t in zip(X, train, strict=True) if t]
    kw = {"taus": TAUS, "n_kernels": 84, "channel_names": NAMES, "random_state": 0}
    models = {"minirocket": MiniRocketRidgeClassifier(**kw).fit(X_train, y[train],
                                                                groups=g[train]),
              "teaser": TEASERClassifier(**kw).fit(X_train, y[train])}
    return models, [x for x, t in zip(X, train, strict=True) if not t]


@needs_aeon
def test_minirocket_calibration_comes_from_grouped_inner_decisions(aeon_models):
    model = aeon_models[0]["minirocket"]
    assert model.calibration_.shape == (3, 2) and np.all(model.calibration_[:, 0] >= 0)
    assert np.all(model.inner_tested_)  # every training event was out of sample once
    give = model.inner_proba_[:, :, 1]
    # labels are the ridge's sign, and P(give) is monotone in the decision
    for t in range(3):
        order = np.argsort(give[t])
        assert np.all(np.diff(model.inner_labels_[t][order]) >= 0) or \
            model.calibration_[t, 0] == 0
    assert model.aeon_versions_["aeon"] == "1.6.0"


@needs_aeon
def test_a_minirocket_row_does_not_depend_on_the_other_events_of_its_request(aeon_models):
    model, X_test = aeon_models[0]["minirocket"], aeon_models[1]
    labels, proba = model.predict_with_proba_taus(X_test, TAUS)
    alone = model.predict_with_proba_taus(X_test[3:4], TAUS)
    np.testing.assert_array_equal(alone[0][:, 0], labels[:, 3])
    np.testing.assert_array_equal(alone[1][:, 0], proba[:, 3])


@needs_aeon
@pytest.mark.parametrize("name", AEON_METHODS)
def test_an_aeon_prefix_row_does_not_depend_on_samples_after_the_cut(aeon_models, name):
    model, X_test = aeon_models[0][name], aeon_models[1]
    labels, proba = model.predict_with_proba_taus(X_test, TAUS)
    rng = np.random.default_rng(7)
    changed = []
    for x in X_test:
        z = x.copy()
        cut = prefix_length(x.shape[0], 0.3)
        z[cut:] = rng.normal(scale=50.0, size=z[cut:].shape)
        changed.append(z)
    again = model.predict_with_proba_taus(changed, TAUS)
    np.testing.assert_array_equal(again[0][0], labels[0])
    np.testing.assert_array_equal(again[1][0], proba[0])
    assert not np.array_equal(again[1][2], proba[2])  # τ = 1 reads the changed samples


@needs_aeon
def test_teaser_decides_itself_and_its_decision_ignores_samples_after_its_point(aeon_models):
    model, X_test = aeon_models[0]["teaser"], aeon_models[1]
    label, when = model.own_early_decisions(X_test)
    assert set(label.tolist()) <= {0, 1} and set(when.tolist()) <= set(TAUS)
    assert model.consecutive_ >= 2
    rng = np.random.default_rng(8)
    changed = []
    for x, tau in zip(X_test, when, strict=True):
        z = x.copy()
        keep = prefix_length(x.shape[0], float(tau))
        z[keep:] = rng.normal(scale=50.0, size=z[keep:].shape)
        changed.append(z)
    label2, when2 = model.own_early_decisions(changed)
    # the decision at its point reads the same samples, so it stops there with that label
    np.testing.assert_array_equal(when2, when)
    np.testing.assert_array_equal(label2, label)


@needs_aeon
def test_teaser_on_a_grid_short_of_the_whole_event_also_decides_at_its_end():
    # aeon's TEASER classifies the whole series as well when the τ grid stops before 1: its
    # decisions fall on the grid's τ or on τ = 1, and its per-τ rows stay on the grid.
    X, y, g = _events()
    train = g != "S2"
    X_train = [x for x, t in zip(X, train, strict=True) if t]
    X_test = [x for x, t in zip(X, train, strict=True) if not t]
    model = TEASERClassifier(taus=(0.3, 0.6), n_kernels=84, channel_names=NAMES,
                             random_state=0).fit(X_train, y[train])
    label, when = model.own_early_decisions(X_test)
    assert set(label.tolist()) <= {0, 1} and set(when.tolist()) <= {0.3, 0.6, 1.0}
    labels, proba = model.predict_with_proba_taus(X_test, [0.3, 0.6])
    assert labels.shape == (2, len(X_test)) and np.allclose(proba.sum(axis=2), 1.0)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_worker_whose_caller_is_killed_stops_too(tmp_path):
    import os
    import signal
    import subprocess
    import time

    # a request whose input is a FIFO nobody writes: the worker blocks reading it
    (tmp_path / "request.json").write_text(json.dumps({"protocol": 1, "task": "versions",
                                                       "params": {}}))
    os.mkfifo(tmp_path / "input.npz")
    caller = subprocess.Popen(
        [sys.executable, "-c", "import subprocess, sys, time; p = subprocess.Popen([sys."
         f"executable, '-I', {str(bridge.WORKER)!r}, {str(tmp_path)!r}]); print(p.pid, "
         "flush=True); time.sleep(60)"], stdout=subprocess.PIPE, text=True)
    worker = int(caller.stdout.readline())

    def alive() -> bool:
        try:
            with open(f"/proc/{worker}/stat") as f:
                return f.read().rsplit(")", 1)[1].split()[0] != "Z"
        except FileNotFoundError:
            return False

    try:
        time.sleep(0.5)
        assert alive()  # blocked on its input
        caller.kill()
        caller.wait(timeout=5)
        deadline = time.monotonic() + 10
        while alive() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not alive(), "the worker outlived the process that started it"
    finally:
        if alive():
            os.kill(worker, signal.SIGKILL)
        caller.stdout.close()
