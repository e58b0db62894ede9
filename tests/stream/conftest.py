"""Shared pieces of the streaming tests: loopback LSL, small fitted models, a short trial.

liblsl is configured for this machine only (and silenced) before any LSL call; tests that
need it skip, with the reason, only where liblsl itself cannot load.
"""

from __future__ import annotations

import uuid

import pytest

from cttm.stream import lsl


@pytest.fixture(scope="session")
def pylsl_loopback(tmp_path_factory):
    lsl.configure_lsl(loopback=True, directory=tmp_path_factory.mktemp("lslcfg"),
                      session_id=f"cttm-test-{uuid.uuid4().hex[:12]}")
    ok, reason = lsl.liblsl_status(loopback=True)
    if not ok:
        pytest.skip(f"liblsl cannot load here: {reason}")
    return lsl.load_pylsl()


@pytest.fixture
def unique_name():
    """Stream names no other test (or test process on this machine) uses."""
    tag = uuid.uuid4().hex[:8]
    return lambda base: f"{base}-{tag}"


def trimmed_trial(seconds: float, *, subject: int = 1, trial: int = 1, seed: int = 0):
    """The first `seconds` of a simulated trial and the events wholly inside it."""
    import numpy as np

    from cttm.data.segment import Annotations, Recording
    from cttm.data.synthetic import SimulatorConfig, simulate

    ds = simulate(SimulatorConfig(n_subjects=subject, n_trials=trial), seed=seed)
    rec, ann = ds.recordings[(subject - 1) * trial + trial - 1], ds.annotations[
        (subject - 1) * trial + trial - 1]
    n = round(seconds * rec.sample_rate_hz)
    short = Recording(signals=rec.signals[:n], channel_names=rec.channel_names,
                      sample_rate_hz=rec.sample_rate_hz, subject=rec.subject, trial=rec.trial)
    inside = np.asarray(ann.onset_s + ann.duration_s <= n / rec.sample_rate_hz + 1e-9)
    events = Annotations(onset_s=ann.onset_s[inside], duration_s=ann.duration_s[inside],
                         label=ann.label[inside], source=ann.source)
    return short, events


@pytest.fixture(scope="session")
def short_trial():
    return trimmed_trial(6.0)


TAUS = (0.25, 0.5, 0.75, 1.0)


@pytest.fixture(scope="session")
def training_data():
    """Events and recordings of 2 simulated subjects (1 trial each): the training side."""
    from cttm.data.synthetic import SimulatorConfig, simulate

    ds = simulate(SimulatorConfig(n_subjects=2, n_trials=1), seed=3)
    return ds


@pytest.fixture(scope="session")
def held_out_trial():
    """8 s of a third subject's trial: the recording the tests stream."""
    return trimmed_trial(8.0, subject=3, trial=1, seed=3)


def _small_cttm():
    from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig
    from cttm.models.cttm import CTTMClassifier

    cfg = CTTMConfig(features=FeatureConfig(n_selected=3),
                     training=TrainingConfig(n_presentations=40))
    return CTTMClassifier(cfg, taus=TAUS, random_state=0)


def _event_model(method, training_data):
    from cttm.data.channels import PAPER_CHANNELS
    from cttm.models.prefix_lr import PrefixLogisticClassifier
    from cttm.stream.training import fit_event_model

    ev = training_data.events
    est = _small_cttm() if method == "cttm" else PrefixLogisticClassifier(taus=TAUS)
    return fit_event_model(est, list(ev.X), ev.y, ev.groups, channel_names=PAPER_CHANNELS,
                           sample_rate_hz=20.0, method=method)


@pytest.fixture(scope="session")
def cttm_event_model(training_data):
    return _event_model("cttm", training_data)


@pytest.fixture(scope="session")
def lr_event_model(training_data):
    return _event_model("prefix-lr", training_data)


@pytest.fixture(scope="session")
def lr_window_model(training_data):
    from cttm.models.prefix_lr import PrefixLogisticClassifier
    from cttm.stream.training import fit_window_model

    model, spec, _ = fit_window_model(PrefixLogisticClassifier(), training_data.recordings,
                                      training_data.annotations, window_samples=10,
                                      hop_samples=2, train_hop_samples=5, method="prefix-lr")
    return model, spec
