"""The field's own anchors under cttm's early-prediction contract (docs/methods.md §8).

``minirocket``
    MiniRocket features with a class-balanced ridge classifier, one per τ, trained on the
    training τ-prefixes (`MiniRocketRidgeClassifier`; aeon, in .venv-aeon).
``teaser``
    TEASER, an early classifier that decides itself when to stop (`TEASERClassifier`;
    aeon, in .venv-aeon).
``nonmyopic``
    tslearn's cost-based NonMyopicEarlyClassifier (`NonMyopicClassifier`; in-process).

aeon requires an older numba than cttm, so its methods run in an environment of their own
(``make anchors`` builds .venv-aeon): `cttm.anchors.bridge` runs a stand-alone worker
script there and exchanges arrays with it through .npz and JSON files only. Every
estimator here sees the same inputs as prefix-lr (every raw channel after EWMA and the
training z-score) and meets the same contract (`cttm.models.EarlyPredictionMixin`); the two
early classifiers also report their own stopping decisions (`own_early_decisions`).
"""

from __future__ import annotations

from cttm.anchors.bridge import aeon_python
from cttm.anchors.minirocket import MiniRocketRidgeClassifier
from cttm.anchors.nonmyopic import NonMyopicClassifier, tslearn_early
from cttm.anchors.teaser import TEASERClassifier

__all__ = ["AEON_METHODS", "MiniRocketRidgeClassifier", "NonMyopicClassifier",
           "TEASERClassifier", "anchor_available", "check_anchor_available"]

# The methods that run in the aeon environment (.venv-aeon, `make anchors`).
AEON_METHODS = ("minirocket", "teaser")


def check_anchor_available(method: str) -> None:
    """Nothing where `method` can run here; else the OptionalDependencyError that says how
    to make it run (`make anchors` for aeon's methods, tslearn for 'nonmyopic')."""
    if method in AEON_METHODS:
        aeon_python(required=True)
    elif method == "nonmyopic":
        tslearn_early()


def anchor_available(method: str) -> bool:
    """Whether `check_anchor_available(method)` passes."""
    from cttm.exceptions import OptionalDependencyError

    try:
        check_anchor_available(method)
    except OptionalDependencyError:
        return False
    return True
