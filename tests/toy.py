"""Toy events shared by the model tests (importable as `toy`: pyproject's pythonpath)."""

import numpy as np


def bump_events(seed=0, n=24, m=4, bump=3.0, subjects=None):
    """`n` events of 10–19 samples × `m` channels, alternately keep and give: give events
    carry a bump of height `bump` in channel 0 over their middle, keep events are noise.

    Returns (X, y), or (X, y, groups) with `subjects` round-robin subjects.
    """
    rng = np.random.default_rng(seed)
    y = np.array([0, 1] * (n // 2))
    X = []
    for label in y:
        length = int(rng.integers(10, 20))
        x = rng.normal(scale=0.5, size=(length, m))
        x[:, 0] += bump * label * np.sin(np.linspace(0, np.pi, length))
        X.append(x)
    return (X, y) if subjects is None else (X, y, np.arange(n) % subjects)
