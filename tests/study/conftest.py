"""A tiny simulated dataset shared by the study tests (4 subjects × 1 trial: 128 events)."""

import pytest

from cttm.data.synthetic import SimulatorConfig, simulate


@pytest.fixture(scope="session")
def tiny_events():
    return simulate(SimulatorConfig(n_subjects=4, n_trials=1), seed=0).events
