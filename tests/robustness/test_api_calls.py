"""Bad library calls: every estimator and data constructor refuses them with a CTTMError.

Rows are kinds of bad call; each estimator-level row runs against all five methods (and
CTTM with a single readout, per_tau=False), fitted once on a tiny dataset. The message
must name the parameter, event, sample or channel at fault.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _kit import CHANNELS, assert_names, write_tiny_dataset

from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig
from cttm.data.tables import load_dataset
from cttm.exceptions import ConfigError, CTTMError, DataError, NotFittedError

TINY = CTTMConfig(features=FeatureConfig(n_selected=2), training=TrainingConfig(n_presentations=40))
TAUS = (0.5, 1.0)


def make(method: str):
    from cttm.models.cttm import CTTMClassifier
    from cttm.models.dtw import DTWClassifier
    from cttm.models.ishii import IshiiClassifier
    from cttm.models.prefix_lr import PrefixLogisticClassifier
    from cttm.models.snn_png import SNNPNGClassifier

    names = list(CHANNELS)
    return {
        "cttm": lambda: CTTMClassifier(TINY, taus=TAUS, channel_names=names, random_state=0),
        "cttm-single": lambda: CTTMClassifier(TINY, taus=TAUS, per_tau=False,
                                              channel_names=names, random_state=0),
        "dtw": lambda: DTWClassifier(n_templates=4, n_features=2, channel_names=names,
                                     random_state=0),
        "ishii": lambda: IshiiClassifier(taus=TAUS, n_features=2, channel_names=names,
                                         random_state=0),
        "snn-png": lambda: SNNPNGClassifier(TINY, taus=TAUS, n_templates=4,
                                            channel_names=names, random_state=0),
        "prefix-lr": lambda: PrefixLogisticClassifier(taus=TAUS, channel_names=names,
                                                      random_state=0),
    }[method]()


METHODS = ["cttm", "cttm-single", "dtw", "ishii", "snn-png", "prefix-lr"]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    events = load_dataset(write_tiny_dataset(tmp_path_factory.mktemp("api") / "ds")).events
    return list(events.X), events.y, events.groups


@pytest.fixture(scope="module")
def fitted(tiny):
    X, y, groups = tiny
    return {m: make(m).fit(X, y, groups=groups) for m in METHODS}


def _nan_event(X):
    bad = [x.copy() for x in X[:3]]
    bad[1][4, 2] = np.nan
    return bad


# (id, call(model, X), error, needles). Each runs on every method.
PREDICT_ROWS = [
    ("tau-nan", lambda m, X: m.predict_proba(X, tau=float("nan")), ConfigError,
     ["'tau'", "nan"]),
    ("tau-seven", lambda m, X: m.predict_proba(X, tau=7), ConfigError, ["'tau'", "7"]),
    ("tau-zero", lambda m, X: m.predict(X, tau=0.0), ConfigError, ["'tau'", "0.0"]),
    ("tau-negative-numpy", lambda m, X: m.predict(X, tau=np.float64(-0.5)), ConfigError,
     ["'tau'", "-0.5"]),
    ("tau-text", lambda m, X: m.predict(X, tau="half"), ConfigError, ["'tau'", "'half'"]),
    ("taus-empty", lambda m, X: m.predict_with_proba_taus(X, []), ConfigError,
     ["taus", "at least one"]),
    ("taus-above-one", lambda m, X: m.predict_with_proba_taus(X, [0.5, 1.5]), ConfigError,
     ["taus", "1.5"]),
    ("taus-decreasing", lambda m, X: m.predict_with_proba_taus(X, [1.0, 0.5]), ConfigError,
     ["strictly increasing"]),
    ("X-nan", lambda m, X: m.predict(_nan_event(X)), DataError,
     ["Event 1", "NaN", "sample 4", "channel 2"]),
    ("X-channels", lambda m, X: m.predict([x[:, :2] for x in X[:2]]), DataError,
     ["Event 0", "2 channels", "3"]),
    ("X-empty", lambda m, X: m.predict([]), DataError, ["no events"]),
    ("X-empty-event", lambda m, X: m.predict([X[0][:0]]), DataError, ["Event 0", "empty"]),
    ("X-one-dimensional", lambda m, X: m.predict([X[0][:, 0]]), DataError,
     ["Event 0", "2-D"]),
    ("X-complex", lambda m, X: m.predict([X[0] + 1j]), DataError, ["Event 0", "complex"]),
    ("X-text", lambda m, X: m.predict([[["a", "b", "c"]]]), DataError,
     ["Event 0", "non-numeric"]),
    ("X-one-array", lambda m, X: m.predict(X[0]), DataError, ["sequence of event matrices"]),
]

FIT_ROWS = [
    ("fit-one-class", lambda m, X, y, g: m.fit(X, np.ones_like(y), groups=g), DataError,
     ["both classes"]),
    ("fit-labels-length", lambda m, X, y, g: m.fit(X, y[:-1], groups=g), DataError,
     ["labels", "events"]),
    ("fit-label-two", lambda m, X, y, g: m.fit(X, np.where(y == 1, 2, 0), groups=g),
     DataError, ["unknown label(s) [2]"]),
    ("fit-labels-text", lambda m, X, y, g: m.fit(X, np.array(["give"] * len(y)), groups=g),
     DataError, ["0 (keep) and 1 (give)"]),
    ("fit-X-nan", lambda m, X, y, g: m.fit(_nan_event(X) + X[3:], y, groups=g), DataError,
     ["Event 1", "NaN"]),
    ("fit-overflow", lambda m, X, y, g: m.fit(
        [x if k != 5 else np.where(np.arange(x.size).reshape(x.shape) == 4, 1e300, x)
         for k, x in enumerate(X)], y, groups=g), DataError,
     ["overflows", "event 5", "1e+300"]),
]

# Rows a method answers differently: one class is a DataError of its own words.
ONE_CLASS_WORDS = {"dtw": "0 keep and 24 give", "snn-png": "0 keep and 24 give"}


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("row", PREDICT_ROWS, ids=[r[0] for r in PREDICT_ROWS])
def test_bad_predict_call_is_refused(row, method, fitted, tiny):
    _, call, error, needles = row
    with pytest.raises(error) as info:
        call(fitted[method], tiny[0])
    assert_names(str(info.value), needles)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("row", FIT_ROWS, ids=[r[0] for r in FIT_ROWS])
def test_bad_fit_call_is_refused(row, method, tiny):
    name, call, error, needles = row
    X, y, groups = tiny
    if name == "fit-one-class" and method in ONE_CLASS_WORDS:
        needles = [ONE_CLASS_WORDS[method]]
    with pytest.raises(error) as info:
        call(make(method), X, y, groups)
    assert_names(str(info.value), needles)


@pytest.mark.parametrize("method", METHODS)
def test_predict_before_fit_is_not_fitted_error(method, tiny):
    with pytest.raises(NotFittedError, match="not fitted yet"):
        make(method).predict(tiny[0])


def test_per_tau_false_serves_any_valid_tau_and_no_other(fitted, tiny):
    """A single-readout model answers every τ in (0, 1], and refuses nan and 7 (defect)."""
    model = fitted["cttm-single"]
    assert model.predict_proba(tiny[0][:2], tau=0.3).shape == (2, 2)
    for tau in (float("nan"), 7, -1, float("inf")):
        with pytest.raises(ConfigError, match="'tau'"):
            model.predict_proba(tiny[0][:2], tau=tau)


# -- data constructors and helpers ---------------------------------------------------------
def _recording(**changes):
    from cttm.data.segment import Recording

    args = {"signals": np.zeros((10, 2)), "channel_names": ("a", "b"), "sample_rate_hz": 20.0,
            "subject": "S1", "trial": 1}
    args.update(changes)
    return Recording(**args)


def _annotations(**changes):
    from cttm.data.segment import Annotations

    args = {"onset_s": np.array([0.0, 1.0]), "duration_s": np.array([0.5, 0.5]),
            "label": np.array(["give", "keep"])}
    args.update(changes)
    return Annotations(**args)


def _segment(**kwargs):
    from cttm.data.segment import segment

    return segment(_recording(), _annotations(onset_s=np.array([0.0, 0.2])), **kwargs)


def _standardize_overflow():
    from cttm.features.smoothing import fit_standardizer

    frames = np.zeros((5, 2))
    frames[3, 1] = 1.7e308
    return fit_standardizer(frames, channel_names=["a", "b"])


def _extractor_overflow():
    from cttm.features.extractor import FeatureExtractor

    rng = np.random.default_rng(0)
    X = [rng.normal(size=(10, 2)) for _ in range(6)]
    X[2][3, 1] = 1e300
    return FeatureExtractor(channel_names=["a", "b"]).fit(X, np.array([0, 1] * 3))


def _experiment(**kwargs):
    from cttm.experiment import run_experiment

    return run_experiment("synthetic", **kwargs)


def _save_dataset_format(tmp: Path):
    from cttm.data.tables import save_dataset

    return save_dataset(tmp / "x", [_recording()], [_annotations()], signal_format="xlsx")


def _read_xdf_option(tmp: Path):
    from cttm.data.xdf import read_xdf

    return read_xdf(tmp / "none.xdf", on_truncated="sometimes")


def _check(name, value):
    from cttm import _validation

    return getattr(_validation, name)(value, "n")


OTHER_ROWS = [
    ("recording-rate-bool", lambda t: _recording(sample_rate_hz=True), DataError,
     ["sample rate", "True"]),
    ("recording-rate-zero", lambda t: _recording(sample_rate_hz=0.0), DataError,
     ["sample rate", "0.0"]),
    ("recording-no-channels", lambda t: _recording(signals=np.zeros((10, 0)),
                                                   channel_names=()), DataError,
     ["no channels"]),
    ("recording-duplicate-channels", lambda t: _recording(channel_names=("a", "a")),
     DataError, ["duplicate channel names ['a']"]),
    ("recording-negative-start", lambda t: _recording(start_time_s=-1.0), DataError,
     ["start time", "-1.0"]),
    ("annotations-negative-onset", lambda t: _annotations(onset_s=np.array([0.0, -1.0])),
     DataError, ["row 2", "onset -1.0"]),
    ("annotations-unknown-label", lambda t: _annotations(label=np.array(["give", "x"])),
     DataError, ["row 2", "'x'"]),
    ("segment-nan-policy", lambda t: _segment(nan_policy="zero"), ConfigError,
     ["'nan_policy'", "'zero'"]),
    ("segment-overlap", lambda t: _segment(), DataError,
     ["row 2", "overlaps the previous event (row 1"]),
    ("standardizer-overflow", lambda t: _standardize_overflow(), DataError,
     ["Channel 'b'", "frame 3", "1.7e+308"]),
    ("extractor-overflow", lambda t: _extractor_overflow(), DataError,
     ["Channel 'b'", "event 2, sample 3", "1e+300"]),
    ("experiment-no-methods", lambda t: _experiment(methods=[]), ConfigError,
     ["'methods'", "at least one"]),
    ("experiment-methods-string", lambda t: _experiment(methods="cttm"), ConfigError,
     ["'methods'"]),
    ("experiment-n-jobs-zero", lambda t: _experiment(methods=["prefix-lr"], n_jobs=0),
     ConfigError, ["'n_jobs'", "Got 0"]),
    ("experiment-nan-policy", lambda t: _experiment(nan_policy="fill"), ConfigError,
     ["'nan_policy'", "'fill'"]),
    ("save-dataset-format", _save_dataset_format, CTTMError, ["signal_format", "'xlsx'"]),
    ("read-xdf-option", _read_xdf_option, ConfigError, ["'on_truncated'", "'sometimes'"]),
    ("check-n-jobs-bool", lambda t: _check("check_n_jobs", True), ConfigError,
     ["'n'", "True"]),
    ("check-positive-int-numpy", lambda t: _check("check_positive_int", np.float64(2.5)),
     ConfigError, ["'n'", "2.5"]),
    ("check-fraction-numpy", lambda t: _check("check_fraction", np.float64(1.5)),
     ConfigError, ["'n'", "1.5"]),
]


@pytest.mark.parametrize("row", OTHER_ROWS, ids=[r[0] for r in OTHER_ROWS])
def test_bad_data_call_is_refused(row, tmp_path):
    _, call, error, needles = row
    with pytest.raises(error) as info:
        call(tmp_path)
    assert_names(str(info.value), needles)
