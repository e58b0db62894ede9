"""The aeon side of `cttm.anchors.bridge`: a stand-alone script run by .venv-aeon's Python.

It imports numpy, scikit-learn and aeon only (never cttm: the environment that runs it has
aeon's numba, not the project's). One run serves one request: ``python -I
_aeon_worker.py FOLDER`` reads ``FOLDER/request.json`` (the task and its parameters) and
``FOLDER/input.npz`` (arrays), and writes ``FOLDER/output.npz`` and
``FOLDER/response.json``. Arrays travel as .npz read with ``allow_pickle=False`` and every
other value as JSON, so nothing is unpickled on either side. A failure is a response with
``ok: false``, the exception's type and message, and the exit status 1.

Tasks
-----
versions
    The versions of aeon, numba, numpy and scikit-learn.
minirocket_fit
    Per τ: MiniRocket fitted on the training τ-prefixes ``X{t}`` (n, C, m_t), a
    StandardScaler (without centring, as aeon's MiniRocketClassifier) and a class-balanced
    RidgeClassifierCV; returns the fitted state as arrays (``t{t}/...``) and each τ's
    out-of-sample decision values on the inner folds ``inner_fold`` (−1: never tested).
minirocket_decision
    The ridge decision values of ``X{t}`` under the state ``t{t}/...`` that
    minirocket_fit returned.
teaser
    TEASER fitted on ``X_train`` (n, C, Q) with ``classification_points``; returns, for
    ``X_test`` (n', C, Q) where given, TEASER's own decisions (label and checkpoint index)
    and, for the τ-prefixes ``P{t}`` (n', C, m_t), the probabilities of TEASER's classifier
    at each τ's checkpoint.
"""

from __future__ import annotations

import json
import sys
import traceback
from pathlib import Path
from typing import ClassVar

import numpy as np

PROTOCOL = 1
# MiniRocket's kernels have length 9; shorter series are zero-padded to 9 (aeon's advice).
MINIROCKET_MIN_POINTS = 9
# aeon's MiniRocketClassifier's ridge penalties.
RIDGE_ALPHAS = np.logspace(-3, 3, 10)


def _pad(X: np.ndarray) -> np.ndarray:
    """(n, C, m) → (n, C, max(m, 9)), zeros put before the series so it ends at its cut."""
    short = MINIROCKET_MIN_POINTS - X.shape[2]
    if short <= 0:
        return X
    return np.concatenate([np.zeros(X.shape[:2] + (short,), dtype=X.dtype), X], axis=2)


def _minirocket(params: dict, seed: int):
    from aeon.transformations.collection.convolution_based import MiniRocket

    return MiniRocket(n_kernels=int(params["n_kernels"]),
                      max_dilations_per_kernel=int(params["max_dilations_per_kernel"]),
                      n_jobs=1, random_state=seed)


def _ridge_pipeline():
    from sklearn.linear_model import RidgeClassifierCV
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    return make_pipeline(StandardScaler(with_mean=False),
                         RidgeClassifierCV(alphas=RIDGE_ALPHAS, class_weight="balanced"))


def _fit_one(X: np.ndarray, y: np.ndarray, params: dict, seed: int):
    transform = _minirocket(params, seed).fit(_pad(X))
    pipe = _ridge_pipeline().fit(transform.transform(_pad(X)), y)
    return transform, pipe


def _decision(transform, pipe, X: np.ndarray) -> np.ndarray:
    return np.asarray(pipe.decision_function(transform.transform(_pad(X))), dtype=np.float64)


def minirocket_fit(params: dict, arrays: dict) -> dict:
    y = np.asarray(arrays["y"], dtype=np.int64)
    fold = np.asarray(arrays["inner_fold"], dtype=np.int64)
    seed = int(params["seed"])
    out = {}
    for t in range(int(params["n_taus"])):
        X = np.asarray(arrays[f"X{t}"], dtype=np.float32)
        transform, pipe = _fit_one(X, y, params, seed)
        names = ("n_channels_per_combination", "channel_indices", "dilations",
                 "n_features_per_dilation", "biases")
        for name, value in zip(names, transform.parameters, strict=True):
            out[f"t{t}/{name}"] = np.asarray(value)
        scaler, ridge = pipe.steps[0][1], pipe.steps[1][1]
        out[f"t{t}/scale"] = np.asarray(scaler.scale_, dtype=np.float64)
        out[f"t{t}/coef"] = np.asarray(ridge.coef_, dtype=np.float64).reshape(1, -1)
        out[f"t{t}/intercept"] = np.asarray(ridge.intercept_, dtype=np.float64).reshape(1)
        out[f"t{t}/alpha"] = np.array([float(ridge.alpha_)])
        inner = np.full(y.shape[0], np.nan)
        for k in np.unique(fold[fold >= 0]):
            test, train = fold == k, fold != k
            if np.unique(y[train]).size < 2:
                continue
            t_k, p_k = _fit_one(X[train], y[train], params, seed)
            inner[test] = _decision(t_k, p_k, X[test])
        out[f"t{t}/inner_decision"] = inner
    return out


def minirocket_decision(params: dict, arrays: dict) -> dict:
    out = {}
    for t in range(int(params["n_taus"])):
        transform = _minirocket(params, 0)
        state = tuple(np.asarray(arrays[f"t{t}/{name}"]) for name in (
            "n_channels_per_combination", "channel_indices", "dilations",
            "n_features_per_dilation", "biases"))
        transform.parameters = (state[0].astype(np.int32), state[1].astype(np.int32),
                                state[2].astype(np.int32), state[3].astype(np.int32),
                                state[4].astype(np.float32))
        transform._n_jobs = 1
        X = _pad(np.asarray(arrays[f"X{t}"], dtype=np.float32))
        features = np.asarray(transform._transform(X), dtype=np.float64)
        coef = np.asarray(arrays[f"t{t}/coef"], dtype=np.float64)
        if features.shape[1] != coef.shape[1]:
            raise ValueError(f"τ index {t}: MiniRocket gave {features.shape[1]} features but "
                             f"the ridge takes {coef.shape[1]}.")
        scaled = features / np.asarray(arrays[f"t{t}/scale"], dtype=np.float64)
        # Row by row (numpy's pairwise sum along each row), so an event's decision is the
        # same whichever other events share its request.
        out[f"decision{t}"] = (scaled * coef[0]).sum(axis=1) + float(
            arrays[f"t{t}/intercept"][0])
    return out


def _padded_minirocket_lr_class():
    """TEASER's classifier at each checkpoint: MiniRocket → scaler → balanced logistic
    regression, on the prefix zero-padded to 9 points (TEASER's one-class SVMs read the
    class probabilities, which a ridge classifier does not give)."""
    from aeon.classification.base import BaseClassifier
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    class PaddedMiniRocketLR(BaseClassifier):
        _tags: ClassVar[dict] = {"capability:multivariate": True}

        def __init__(self, n_kernels=10_000, max_dilations_per_kernel=32,
                     random_state=None):
            self.n_kernels = n_kernels
            self.max_dilations_per_kernel = max_dilations_per_kernel
            self.random_state = random_state
            super().__init__()

        def _fit(self, X, y):
            seed = self.random_state
            if isinstance(seed, np.random.RandomState):
                seed = int(seed.randint(np.iinfo(np.int32).max))
            self.transform_ = _minirocket(
                {"n_kernels": self.n_kernels,
                 "max_dilations_per_kernel": self.max_dilations_per_kernel}, seed)
            Xp = _pad(np.asarray(X, dtype=np.float32))
            self.transform_.fit(Xp)
            self.pipe_ = make_pipeline(
                StandardScaler(), LogisticRegression(class_weight="balanced", max_iter=1000))
            self.pipe_.fit(self.transform_.transform(Xp), y)
            return self

        def _predict_proba(self, X):
            Xp = _pad(np.asarray(X, dtype=np.float32))
            return self.pipe_.predict_proba(self.transform_.transform(Xp))

        def _predict(self, X):
            proba = self._predict_proba(X)
            return self.classes_[np.argmax(proba, axis=1)]

    return PaddedMiniRocketLR


def teaser(params: dict, arrays: dict) -> dict:
    from aeon.classification.early_classification import TEASER

    seed = int(params["seed"])
    estimator = _padded_minirocket_lr_class()(
        n_kernels=int(params["n_kernels"]),
        max_dilations_per_kernel=int(params["max_dilations_per_kernel"]), random_state=seed)
    points = [int(p) for p in params["classification_points"]]
    y = np.asarray(arrays["y"], dtype=np.int64)
    model = TEASER(estimator=estimator, classification_points=points, random_state=seed,
                   n_jobs=1).fit(np.asarray(arrays["X_train"], dtype=np.float64), y)
    used = [int(p) for p in model._classification_points]
    # TEASER always classifies the whole series too: it appends the series length as the
    # last point when the τ grid stops short of τ = 1.
    length = int(np.asarray(arrays["X_train"]).shape[-1])
    if used not in (points, [*points, length]):
        raise ValueError(f"TEASER kept the classification points {used} of {points}.")
    out = {"consecutive": np.array([int(model._consecutive_predictions)])}
    if "X_test" in arrays:  # TEASER's own decisions on whole events
        labels, _ = model.predict(np.asarray(arrays["X_test"], dtype=np.float64))
        state = np.asarray(model.get_state_info(), dtype=np.int64)
        out["decision_label"] = np.asarray(labels, dtype=np.int64)
        out["decision_point"] = state[:, 0].copy()
    give = int(np.flatnonzero(np.asarray(model.classes_) == 1)[0])
    for t, m in enumerate(int(p) for p in params["tau_points"]):
        P = np.asarray(arrays[f"P{t}"], dtype=np.float64)
        index = points.index(m)
        proba = np.asarray(model.estimators_[index].predict_proba(P), dtype=np.float64)
        out[f"proba{t}"] = np.column_stack([1.0 - proba[:, give], proba[:, give]])
    return out


def versions(params: dict, arrays: dict) -> dict:
    return {}


TASKS = {"versions": versions, "minirocket_fit": minirocket_fit,
         "minirocket_decision": minirocket_decision, "teaser": teaser}


def _versions() -> dict:
    from importlib import metadata

    out = {}
    for package in ("aeon", "numba", "numpy", "scikit-learn"):
        try:
            out[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            out[package] = "absent"
    return out


def main(folder: str) -> int:
    root = Path(folder)
    response: dict = {"protocol": PROTOCOL}
    try:
        request = json.loads((root / "request.json").read_text(encoding="utf-8"))
        if request.get("protocol") != PROTOCOL:
            raise ValueError(f"protocol {request.get('protocol')!r}; this worker speaks "
                             f"{PROTOCOL}")
        task = TASKS.get(request.get("task"))
        if task is None:
            raise ValueError(f"unknown task {request.get('task')!r}")
        path = root / "input.npz"
        arrays = {}
        if path.exists():
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        out = task(request.get("params", {}), arrays)
        np.savez(root / "output.npz", **out)
        response.update(ok=True, versions=_versions())
        status = 0
    except Exception as exc:  # every failure becomes a response the caller reads
        response.update(ok=False, error_type=type(exc).__name__, error=str(exc),
                        traceback=traceback.format_exc(limit=8))
        status = 1
    (root / "response.json").write_text(json.dumps(response), encoding="utf-8")
    return status


def _die_with_parent() -> None:
    """On Linux, have this worker stopped (SIGTERM) when the process that started it dies,
    so that a killed evaluation leaves no aeon fit running on (a fit may take hours)."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes
    import os
    import signal

    parent = os.getppid()
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent died before the request could be made
        sys.exit(1)


if __name__ == "__main__":
    _die_with_parent()
    sys.exit(main(sys.argv[1]))
