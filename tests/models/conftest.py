"""Shared fixtures of the model tests."""

import numpy as np
import pytest

from cttm.data.synthetic import SimulatorConfig, simulate


def held_out_split(n_trials: int, n_subjects: int = 3, held_out: str = "P03"):
    """Simulated events split into training subjects and one held-out subject:
    (X_train, y_train, X_test, y_test)."""
    ev = simulate(SimulatorConfig(n_subjects=n_subjects, n_trials=n_trials), seed=0).events
    X, y, g = list(ev.X), np.asarray(ev.y), np.asarray(ev.groups)
    train, test = g != held_out, g == held_out
    return ([x for x, m in zip(X, train, strict=True) if m], y[train],
            [x for x, m in zip(X, test, strict=True) if m], y[test])


@pytest.fixture(scope="module")
def one_trial_split():
    """3 simulated subjects × 1 trial, subject P03 held out."""
    return held_out_split(n_trials=1)


@pytest.fixture(scope="module")
def two_trial_split():
    """3 simulated subjects × 2 trials, subject P03 held out."""
    return held_out_split(n_trials=2)
