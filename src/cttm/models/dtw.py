"""DTW-kNN baseline (§V-C, docs/methods.md §8): multi-dimensional DTW over the selected features.

Multi-dimensional DTW in the sense of ten Holt et al. (2007): one warping path shared by
all m dimensions, local cost the 1-norm Σ_k |a_k(i) − b_k(j)|, standard step pattern
(match, insertion, deletion, each adding the local cost once, no weights). The distance
is the *unnormalised* cumulative cost of the best path unless `normalize` says otherwise.
For series a of n samples and b of m samples (0-based), the recurrence is

    d(i, j) = Σ_k |a_k(i) − b_k(j)|
    D(0, 0) = d(0, 0)
    D(i, j) = d(i, j) + min(D(i − 1, j − 1), D(i − 1, j), D(i, j − 1))

with D = ∞ outside the grid (and outside the Sakoe-Chiba band when `window` is set), and
the distance is D(n − 1, m − 1), divided by the path length ("path") or by n + m
("n+m") when asked. Among equal-cost predecessors the diagonal wins, which fixes the
path length. The kernels are numba-compiled; the nearest-template search uses LB_Kim and
early abandoning, both exact (they only skip templates that cannot be among the nearest).

References
----------
G. A. ten Holt, M. J. T. Reinders and E. A. Hendriks, "Multi-dimensional dynamic time
warping for gesture recognition", Proc. ASCI conference, 2007 (the shared-path
multi-dimensional DTW with a 1-norm local cost).
H. Sakoe and S. Chiba, "Dynamic programming algorithm optimization for spoken word
recognition", IEEE Trans. ASSP 26(1), 43–49, 1978 (the step pattern and the band).
S.-W. Kim, S. Park and W. W. Chu, "An index-based approach for similarity search
supporting time warping in large sequence databases", Proc. ICDE, 2001 (LB_Kim).
The paper's use of it as a baseline: §V-C; our reading: docs/methods.md §8.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar

import numba
import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

from cttm._prefix import truncate_events
from cttm._types import FloatArray
from cttm._validation import check_choice, check_fitted, check_labels, check_positive_int
from cttm.config import FeatureConfig, PreprocessConfig
from cttm.exceptions import ConfigError, DataError
from cttm.models._common import (
    TemplateVoteMixin,
    check_class_counts,
    check_raw_events,
    draw_templates,
    make_feature_extractor,
)
from cttm.models._constraints import Constraint, choice, constraints, int_in, number_in
from cttm.models._contract import EarlyPredictionMixin, resolve_seed

__all__ = ["DTWClassifier", "dtw_distance"]

_FITTED = ("feature_extractor_", "templates_", "template_labels_", "n_channels_in_")
_NORMALIZE_CODES = {None: 0, "path": 1, "n+m": 2}


# -- kernels -------------------------------------------------------------------------------
@numba.njit(cache=True)
def _band(n: int, m: int, radius: int) -> tuple[int, int]:
    """Allowed j − i offsets of the Sakoe-Chiba band, widened so the end cell is reachable.

    Same band as tslearn's `sakoe_chiba_mask`: for n ≤ m, −r ≤ j − i ≤ (m − n) + r; a
    negative radius means no band.
    """
    if radius < 0:
        return -(n - 1), m - 1
    if n <= m:
        return -radius, (m - n) + radius
    return -((n - m) + radius), radius


@numba.njit(cache=True)
def _dtw_core(a: FloatArray, b: FloatArray, radius: int, threshold: float) -> tuple[float, int]:
    """Cumulative cost and length of the best warping path of `a` (n, d) and `b` (m, d).

    Returns (inf, 0) as soon as every cell of a row exceeds `threshold` (costs are
    non-negative, so the final cost would too: early abandoning is exact). Among
    equal-cost predecessors the diagonal wins, which makes the path length well defined.
    """
    n, m, d = a.shape[0], b.shape[0], a.shape[1]
    lo, hi = _band(n, m, radius)
    prev = np.full(m, np.inf)
    cur = np.full(m, np.inf)
    prev_len = np.zeros(m, dtype=np.int64)
    cur_len = np.zeros(m, dtype=np.int64)
    for i in range(n):
        j0 = max(0, i + lo)
        j1 = min(m - 1, i + hi)
        for j in range(m):
            cur[j] = np.inf
        row_min = np.inf
        for j in range(j0, j1 + 1):
            cost = 0.0
            for k in range(d):
                cost += abs(a[i, k] - b[j, k])
            if i == 0 and j == 0:
                best, steps = 0.0, 0
            else:
                best, steps = np.inf, 0
                if i > 0 and j > 0:
                    best, steps = prev[j - 1], prev_len[j - 1]
                if i > 0 and prev[j] < best:
                    best, steps = prev[j], prev_len[j]
                if j > 0 and cur[j - 1] < best:
                    best, steps = cur[j - 1], cur_len[j - 1]
            cur[j] = best + cost
            cur_len[j] = steps + 1
            if cur[j] < row_min:
                row_min = cur[j]
        if row_min > threshold:
            return np.inf, 0
        prev, cur = cur, prev
        prev_len, cur_len = cur_len, prev_len
    return prev[m - 1], prev_len[m - 1]


@numba.njit(cache=True)
def _radius(n: int, m: int, window_fraction: float, window_samples: int) -> int:
    if window_samples >= 0:
        return window_samples
    if window_fraction >= 0.0:
        return math.ceil(window_fraction * max(n, m) - 1e-9)
    return -1


@numba.njit(cache=True)
def _normalizer(n: int, m: int, steps: int, code: int) -> float:
    if code == 1:
        return float(steps)
    if code == 2:
        return float(n + m)
    return 1.0


@numba.njit(cache=True)
def _distance(a, b, window_fraction, window_samples, code, threshold):
    """Normalised DTW distance, inf when it certainly exceeds `threshold`."""
    n, m = a.shape[0], b.shape[0]
    r = _radius(n, m, window_fraction, window_samples)
    # The normalised distance is at least raw / (longest possible path, n + m − 1).
    if code == 1:
        raw_threshold = threshold * (n + m - 1)
    elif code == 2:
        raw_threshold = threshold * (n + m)
    else:
        raw_threshold = threshold
    raw, steps = _dtw_core(a, b, r, raw_threshold)
    if not np.isfinite(raw):
        return np.inf
    value = raw / _normalizer(n, m, steps, code)
    return value if value <= threshold else np.inf


@numba.njit(cache=True)
def _lb_kim(a, b, code):
    """LB_Kim lower bound: every path holds the first and the last cell (normalised)."""
    n, m, d = a.shape[0], b.shape[0], a.shape[1]
    lb = 0.0
    for k in range(d):
        lb += abs(a[0, k] - b[0, k])
    if n > 1 or m > 1:
        for k in range(d):
            lb += abs(a[n - 1, k] - b[m - 1, k])
    if code == 1:
        return lb / (n + m - 1)
    if code == 2:
        return lb / (n + m)
    return lb


@numba.njit(cache=True)
def _class_knn(q_data, q_off, t_data, t_off, t_class, n_classes, k,
               window_fraction, window_samples, code):
    """The k smallest distances from each query to the templates of each class.

    Returns (n_queries, n_classes, k), ascending, inf where a class has fewer than k
    templates. Templates are visited in LB_Kim order and abandoned against the current
    k-th best of their class, so the result equals the exhaustive search.
    """
    n_q = q_off.shape[0] - 1
    n_t = t_off.shape[0] - 1
    out = np.full((n_q, n_classes, k), np.inf)
    lbs = np.empty(n_t)
    for qi in range(n_q):
        a = q_data[q_off[qi]:q_off[qi + 1]]
        for ti in range(n_t):
            lbs[ti] = _lb_kim(a, t_data[t_off[ti]:t_off[ti + 1]], code)
        order = np.argsort(lbs, kind="mergesort")
        for oi in range(n_t):
            ti = order[oi]
            c = t_class[ti]
            best = out[qi, c]
            kth = best[k - 1]
            if lbs[ti] > kth:
                continue
            dist = _distance(a, t_data[t_off[ti]:t_off[ti + 1]],
                             window_fraction, window_samples, code, kth)
            if dist < kth:
                # Insert, keeping the k best ascending.
                pos = k - 1
                while pos > 0 and best[pos - 1] > dist:
                    best[pos] = best[pos - 1]
                    pos -= 1
                best[pos] = dist
    return out


# -- parameter handling --------------------------------------------------------------------
def _window_args(window: Any) -> tuple[float, int]:
    """(fraction, samples) for the kernels; −1 marks the unused one."""
    if window is None:
        return -1.0, -1
    if isinstance(window, bool):
        raise ConfigError(f"The 'window' parameter must be None, an int >= 0 or a float in "
                          f"(0, 1]. Got {window!r}.")
    if isinstance(window, int | np.integer):
        if window < 0:
            raise ConfigError(f"The 'window' parameter must be None, an int >= 0 or a float in "
                              f"(0, 1]. Got {window!r}.")
        return -1.0, int(window)
    if isinstance(window, float | np.floating) and 0.0 < window <= 1.0:
        return float(window), -1
    raise ConfigError(f"The 'window' parameter must be None, an int >= 0 (samples) or a float "
                      f"in (0, 1] (fraction of the longer series). Got {window!r}.")


def _as_series(x: Any, name: str) -> FloatArray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] == 0:
        raise DataError(f"{name} must be a non-empty array of shape (n, d) or (n,). "
                        f"Got shape {arr.shape}.")
    if not np.all(np.isfinite(arr)):
        raise DataError(f"{name} holds non-finite values.")
    return np.ascontiguousarray(arr)


def dtw_distance(a: Any, b: Any, *, window: int | float | None = None,
                 normalize: str | None = None) -> float:
    """Multi-dimensional DTW distance with the 1-norm local cost (ten Holt 2007).

    Parameters
    ----------
    a : array-like of shape (n, d) or (n,)
    b : array-like of shape (m, d) or (m,)
        Two series with the same number of dimensions d.
    window : int, float or None
        Sakoe-Chiba band: an int is a radius in samples, a float in (0, 1] a fraction of
        the longer series (radius = ceil(window·max(n, m))); widened by |n − m| towards
        the longer side so that the end cell is reachable (as tslearn). None: no band.
    normalize : {None, "path", "n+m"}
        None: the cumulative cost of the best path (default, as docs/methods.md §8). "path":
        divided by the length of that path; "n+m": divided by n + m.

    Returns
    -------
    float

    Examples
    --------
    >>> dtw_distance([0.0, 1.0, 2.0], [0.0, 2.0])
    1.0
    >>> dtw_distance([[0.0, 0.0], [1.0, 3.0]], [[1.0, 1.0]])
    4.0
    """
    a2, b2 = _as_series(a, "a"), _as_series(b, "b")
    if a2.shape[1] != b2.shape[1]:
        raise DataError(f"a has {a2.shape[1]} dimensions but b has {b2.shape[1]}; DTW needs "
                        "the same dimensions.")
    frac, samples = _window_args(window)
    code = _NORMALIZE_CODES[check_choice(normalize, "normalize", ("path", "n+m"))
                            if normalize is not None else None]
    return float(_distance(a2, b2, frac, samples, code, np.inf))


def _pack(series: Sequence[FloatArray]) -> tuple[FloatArray, np.ndarray]:
    """Ragged series as one contiguous (Σ L, d) array plus offsets, for the kernels."""
    offsets = np.zeros(len(series) + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([s.shape[0] for s in series])
    return np.ascontiguousarray(np.concatenate(series, axis=0)), offsets


# -- estimator -----------------------------------------------------------------------------
class DTWClassifier(TemplateVoteMixin, EarlyPredictionMixin, ClassifierMixin, BaseEstimator):
    """DTW-kNN baseline (§V-C): nearest training templates by multi-dimensional DTW.

    `fit` learns the FeatureExtractor (z-score statistics, χ² selection of m encodings) on
    the training events and draws `n_templates` random training events per class as
    templates. A query — an observed (possibly truncated) event — is encoded with the
    same extractor and compared with every template's encoding; with ``tau`` the templates
    are first cut to their own τ-prefix (n_τ = max(1, ceil(τ·L))), so a prefix is compared
    with training prefixes at the same τ (docs/methods.md §8). Each prefix is encoded on its
    own, so filters never see samples after the cut.

    Decision rule: D_c = the mean of the `n_neighbors` smallest distances to templates of
    class c; predict argmin_c D_c. With ``n_neighbors=1`` (the paper's) this is exactly
    1-NN; larger k gives the local-mean k-NN rule (Mitani & Hamamoto 2006), which keeps
    `predict` equal to the argmax of `predict_proba`. Exact ties go to class 0 (keep).

    Parameters
    ----------
    n_templates : int, default 20
        Templates per class (docs/methods.md §8: 20); all events of a class when it has fewer.
    n_neighbors : int, default 1
        k nearest templates per class in the rule above.
    window : int, float or None, default None
        Sakoe-Chiba band (see `dtw_distance`); None = unconstrained, as the paper.
    normalize : {None, "path", "n+m"}, default None
        Distance normalisation (see `dtw_distance`); None = unnormalised cumulative cost.
    n_features : int or None, default None
        m, the number of selected encodings; None takes ``features.n_selected`` (10, §V-B).
    preprocess : PreprocessConfig, optional
    features : FeatureConfig, optional
        Passed to the FeatureExtractor.
    channel_names : sequence of str, optional
        Names of the M raw channels, recorded so predictions can match data by name.
    sample_rate_hz : float, optional
        Rate of the training data, recorded so data at another rate are refused.
    random_state : int or None, default None
        Seed of the template draw (None: fresh entropy, as in scikit-learn).

    Attributes
    ----------
    feature_extractor_ : FeatureExtractor
        Fitted on the training events only.
    classes_ : ndarray of shape (2,)
        ``[0, 1]`` (keep, give).
    n_channels_in_ : int
        M raw channels seen in fit.
    template_indices_ : ndarray of int, shape (n_templates_total,)
        Positions of the templates in the training X, class 0 first, each class sorted.
    template_labels_ : ndarray of int, shape (n_templates_total,)
    templates_ : list of ndarray of shape (L_j, M)
        The templates' raw event matrices (copies), cut to prefixes at predict time.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> y = np.array([0, 1] * 10)
    >>> X = [rng.normal(size=(12, 3)) + 5.0 * label * (np.arange(3) == 0) for label in y]
    >>> clf = DTWClassifier(n_templates=5, n_features=2, random_state=0).fit(X, y)
    >>> clf.predict(X[:4]).tolist()
    [0, 1, 0, 1]
    >>> clf.predict([x[:6] for x in X[:4]], tau=0.5).tolist()
    [0, 1, 0, 1]
    """

    _parameter_constraints: ClassVar[dict[str, Constraint]] = constraints(
        "n_templates", "n_neighbors", "n_features", "preprocess", "features", "channel_names",
        "sample_rate_hz", "random_state",
        window=Constraint(lambda v: v is None or int_in(0, 1_000_000)(v) or (
            isinstance(v, float) and number_in(0.0, 1.0)(v)),
            "None, a number of samples in [0, 1000000] or a fraction in (0, 1]"),
        normalize=choice(None, "path", "n+m"))

    def __init__(
        self,
        n_templates: int = 20,
        n_neighbors: int = 1,
        window: int | float | None = None,
        normalize: str | None = None,
        n_features: int | None = None,
        preprocess: PreprocessConfig | None = None,
        features: FeatureConfig | None = None,
        channel_names: Sequence[str] | None = None,
        sample_rate_hz: float | None = None,
        random_state: int | None = None,
    ) -> None:
        self.n_templates = n_templates
        self.n_neighbors = n_neighbors
        self.window = window
        self.normalize = normalize
        self.n_features = n_features
        self.preprocess = preprocess
        self.features = features
        self.channel_names = channel_names
        self.sample_rate_hz = sample_rate_hz
        self.random_state = random_state

    _fitted_attributes = _FITTED

    def _check_params(self) -> tuple[int, int, float, int, int]:
        n_templates = check_positive_int(self.n_templates, "n_templates")
        k = check_positive_int(self.n_neighbors, "n_neighbors")
        if k > n_templates:
            raise ConfigError(f"The 'n_neighbors' parameter ({k}) exceeds 'n_templates' "
                              f"({n_templates}); at most n_templates neighbours per class exist.")
        frac, samples = _window_args(self.window)
        if self.normalize is not None:
            check_choice(self.normalize, "normalize", ("path", "n+m"))
        return n_templates, k, frac, samples, _NORMALIZE_CODES[self.normalize]

    def fit(self, X: Sequence[Any], y: Any, groups: Any = None) -> DTWClassifier:
        """Fit the feature extractor and draw the templates.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
            Training event matrices X_k (§III), full length, raw channels, time-major.
        y : array-like of int, shape (n_events,)
            1 = turn-giving, 0 = turn-keeping.
        groups : array-like, optional
            Subject ids; accepted for a uniform interface, not used.

        Returns
        -------
        self
        """
        self._check_parameters()
        n_templates, k, _, _, _ = self._check_params()
        events = check_raw_events(X)
        labels = check_labels(y, len(events))
        check_class_counts(labels, k)
        extractor = make_feature_extractor(self.preprocess, self.features, self.n_features,
                                           self.channel_names).fit(events, labels)
        indices = draw_templates(labels, n_templates, resolve_seed(self.random_state))
        self.feature_extractor_ = extractor
        self.template_indices_ = indices
        self.template_labels_ = labels[indices]
        self.templates_ = [events[i].copy() for i in indices]
        self._record_input(events, self.channel_names, self.sample_rate_hz)
        return self

    def class_distances(self, X: Sequence[Any], tau: float | None = None) -> FloatArray:
        """D_c: mean distance to the `n_neighbors` nearest templates of each class.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
            Observed events X_k^τ (already truncated by the caller), raw channels.
        tau : float in (0, 1], optional
            Observation fraction of X; templates are cut to their τ-prefix. None: τ = 1,
            the full templates.

        Returns
        -------
        ndarray of shape (n_events, 2)
            Column c is D_c (class 0 = keep, 1 = give).
        """
        check_fitted(self, _FITTED)
        _, k, frac, samples, code = self._check_params()
        events = check_raw_events(X, self.n_channels_in_)
        templates = truncate_events(self.templates_, self._resolve_tau(tau))
        q_data, q_off = _pack(self.feature_extractor_.transform(events))
        t_data, t_off = _pack(self.feature_extractor_.transform(templates))
        nearest = _class_knn(q_data, q_off, t_data, t_off,
                             self.template_labels_.astype(np.int64), 2, k, frac, samples, code)
        return nearest.mean(axis=2)

    def _class_evidence(self, X: Sequence[Any], tau: float | None) -> FloatArray:
        # The distance to the other class's templates is this class's evidence:
        # P(give) = D_keep / (D_keep + D_give), decision = D_keep − D_give.
        return self.class_distances(X, tau)[:, ::-1]

    # -- stored state (model files: cttm.models.persist) -------------------------------
    def model_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """(meta, arrays): the extractor and the templates, as JSON values and arrays."""
        from cttm.models._state import input_meta, pack_ragged, prefixed

        check_fitted(self, _FITTED)
        arrays = {**prefixed("extractor/", self.feature_extractor_.to_arrays()),
                  **prefixed("templates/", pack_ragged(self.templates_)),
                  "template_indices": np.asarray(self.template_indices_, dtype=np.int64),
                  "template_labels": np.asarray(self.template_labels_, dtype=np.int64)}
        return input_meta(self), arrays

    @classmethod
    def from_model_state(cls, params: dict[str, Any], meta: dict[str, Any],
                         arrays: dict[str, np.ndarray]) -> DTWClassifier:
        """A fitted model from `model_state` output and its parameters (DataError if the
        pieces disagree)."""
        from cttm._validation import stored_array
        from cttm.features.extractor import FeatureExtractor
        from cttm.models._state import restore_inputs, sub_arrays, unpack_ragged

        model = cls(**params)
        _, k, _, _, _ = model._check_params()
        spec = make_feature_extractor(model.preprocess, model.features, model.n_features,
                                      model.channel_names)
        ex = FeatureExtractor.from_arrays(sub_arrays(arrays, "extractor/"),
                                          **spec.get_params())
        templates = unpack_ragged(sub_arrays(arrays, "templates/"), ex.n_channels_in_,
                                  "DTW templates")
        n = len(templates)
        labels = stored_array(arrays, "template_labels", kind="i", shape=(n,), owner="model")
        indices = stored_array(arrays, "template_indices", kind="i", shape=(n,), owner="model")
        if np.any((labels != 0) & (labels != 1)) or np.any(np.bincount(labels, minlength=2)
                                                           < k):
            raise DataError(f"The stored DTW templates need labels 0/1 and at least "
                            f"n_neighbors={k} of each class.")
        restore_inputs(model, meta, ex.n_channels_in_)
        model.feature_extractor_ = ex
        model.classes_ = np.array([0, 1])
        model.template_indices_ = indices
        model.template_labels_ = labels
        model.templates_ = templates
        return model
