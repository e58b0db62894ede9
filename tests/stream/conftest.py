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
    lsl.configure_lsl(loopback=True, directory=tmp_path_factory.mktemp("lslcfg"))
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
