"""SNN-PNG baseline (§V-C, docs/methods.md §8; Rekabdar et al. 2017) as a scikit-learn estimator.

The same front end and STDP-trained networks as CTTM — FeatureExtractor → PercentileQuantizer
→ one network per selected feature, built by `train_snn_bank` with the same config and
`random_state`, hence the very same networks — but the response of each network is read
as a spike string (one character per ms with firing: the set of neurons firing then) and
compared with templates by the Jaccard-weighted LCS of `cttm.descriptors.spike_strings`.

Templates are `n_templates` seeded random training events per class. At fit time every
template's τ-prefix, for every τ in `taus`, is encoded from its own samples only and its
strings stored, so a test prefix observed at τ is compared with the templates' prefixes at
the same τ. Similarity of a query and a template = Σ over the m networks of the
normalised weighted LCS of their strings; the class score is the mean of the
`n_neighbors` highest similarities to templates of that class (1-NN by default).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

from cttm._parallel import resolve_n_jobs
from cttm._types import FloatArray
from cttm._validation import check_fitted, check_fraction, check_labels, check_positive_int
from cttm.config import PAPER_TAUS, CTTMConfig
from cttm.descriptors.spike_strings import SpikeStrings, similarity_matrix, spike_strings
from cttm.exceptions import ConfigError
from cttm.models._common import (
    TemplateVoteMixin,
    check_class_counts,
    check_raw_events,
    draw_templates,
    fitted_taus,
)
from cttm.models._contract import EarlyPredictionMixin, resolve_seed
from cttm.models.snn_bank import fit_snn_front_end, restore_snn_front_end

__all__ = ["SNNPNGClassifier"]

_FITTED = ("feature_extractor_", "quantizer_", "bank_", "template_strings_", "taus_",
           "n_channels_in_")


class SNNPNGClassifier(TemplateVoteMixin, EarlyPredictionMixin, ClassifierMixin,
                       BaseEstimator):
    """SNN-PNG baseline: nearest templates by Jaccard-weighted LCS of spike strings.

    Decision rule: with S(q, t) = Σ_i sim_i(q, t) over the m networks (each sim in
    [0, 1], so S in [0, m]), the score of class c is s_c = mean of the `n_neighbors`
    largest S(q, t) over templates t of class c; predict argmax_c s_c, exact ties → 0
    (keep). ``n_neighbors=1`` is the paper's 1-NN.

    Parameters
    ----------
    config : CTTMConfig, optional
        Front-end and network settings, shared with CTTM (default: the paper's).
    taus : sequence of float
        Observation fractions τ at which template strings are precomputed (§V-C:
        0.1, …, 1.0); `predict(X, tau=τ)` needs τ among them (None means 1.0).
    n_templates : int, default 20
        Templates per class (docs/methods.md §8); all events of a class when it has fewer.
    n_neighbors : int, default 1
        Number of most similar templates per class averaged in the rule above.
    jaccard_threshold : float in (0, 1], default 0.5
        θ: two firing sets match when their Jaccard index is at least θ.
    channel_names : sequence of str, optional
        Names of the M raw channels, recorded so predictions can match data by name.
    sample_rate_hz : float, optional
        Rate of the training data, recorded so data at another rate are refused.
    random_state : int or None, default None
        Seed of the networks (as CTTM's) and of the template draw (None: fresh entropy,
        as in scikit-learn).
    n_jobs : int, default 1
        Threads for STDP training, response simulation and string comparison (−1: all).

    Attributes
    ----------
    feature_extractor_, quantizer_ : fitted front end (training events only)
    bank_ : SNNBank
        The m STDP-trained networks.
    classes_ : ndarray of shape (2,)
        ``[0, 1]`` (keep, give).
    n_channels_in_ : int
        M raw channels seen in fit.
    taus_ : ndarray of shape (n_taus,)
    template_indices_ : ndarray of int, shape (n_templates_total,)
        Positions of the templates in the training X, class 0 first, each class sorted.
    template_labels_ : ndarray of int, shape (n_templates_total,)
    template_strings_ : list over τ of list over networks of SpikeStrings
        ``template_strings_[t][i]`` holds the strings of network i for every template's
        prefix at ``taus_[t]``, in template order.

    Examples
    --------
    >>> from cttm.config import CTTMConfig, FeatureConfig, TrainingConfig
    >>> rng = np.random.default_rng(0)
    >>> y = np.array([0, 1] * 6)
    >>> X = [rng.normal(size=(10, 3)) + 2.0 * label for label in y]
    >>> cfg = CTTMConfig(features=FeatureConfig(n_selected=2),
    ...                  training=TrainingConfig(n_presentations=20))
    >>> clf = SNNPNGClassifier(cfg, taus=(0.5, 1.0), n_templates=3).fit(X, y)
    >>> clf.predict_proba([x[:5] for x in X[:2]], tau=0.5).shape
    (2, 2)
    """

    def __init__(
        self,
        config: CTTMConfig | None = None,
        *,
        taus: Sequence[float] = PAPER_TAUS,
        n_templates: int = 20,
        n_neighbors: int = 1,
        jaccard_threshold: float = 0.5,
        channel_names: Sequence[str] | None = None,
        sample_rate_hz: float | None = None,
        random_state: int | None = None,
        n_jobs: int = 1,
    ) -> None:
        self.config = config
        self.taus = taus
        self.n_templates = n_templates
        self.n_neighbors = n_neighbors
        self.jaccard_threshold = jaccard_threshold
        self.channel_names = channel_names
        self.sample_rate_hz = sample_rate_hz
        self.random_state = random_state
        self.n_jobs = n_jobs

    _fitted_attributes = _FITTED

    # -- parameters --------------------------------------------------------------------
    def _config(self) -> CTTMConfig:
        cfg = self.config if self.config is not None else CTTMConfig()
        if not isinstance(cfg, CTTMConfig):
            raise ConfigError(f"The 'config' parameter must be a CTTMConfig. Got {cfg!r}.")
        return cfg

    def _check_params(self) -> tuple[int, int, float]:
        n_templates = check_positive_int(self.n_templates, "n_templates")
        k = check_positive_int(self.n_neighbors, "n_neighbors")
        if k > n_templates:
            raise ConfigError(f"The 'n_neighbors' parameter ({k}) exceeds 'n_templates' "
                              f"({n_templates}); at most n_templates neighbours per class exist.")
        theta = check_fraction(self.jaccard_threshold, "jaccard_threshold")
        resolve_n_jobs(self.n_jobs)  # the one n_jobs rule of the thread pools
        return n_templates, k, theta

    # -- encoding ----------------------------------------------------------------------
    def _strings(self, events: list[np.ndarray], taus: np.ndarray) -> list[list[SpikeStrings]]:
        """Strings of each τ-prefix of each event, each prefix encoded from its own samples.

        Returns [τ][network] SpikeStrings with one string per event, in event order.
        """
        per_tau = [self.quantizer_.transform(encoded)
                   for encoded in self.feature_extractor_.transform_prefixes(events, taus)]
        prefix_levels = [[per_tau[t][e] for t in range(taus.size)] for e in range(len(events))]
        out: list[list[SpikeStrings]] = [[] for _ in taus]
        for i in range(self.bank_.n_features):
            batch = self.bank_.responses(prefix_levels, i, n_jobs=self.n_jobs)
            strings = spike_strings(batch.spikes, len(batch), batch.n_neurons)
            # Responses come in the simulator's order; index them by (prefix, event).
            where = np.empty((taus.size, len(events)), dtype=np.int64)
            where[batch.prefix_index, batch.event_index] = np.arange(len(batch))
            for t in range(taus.size):
                out[t].append(strings.take(where[t]))
        return out

    # -- fit ---------------------------------------------------------------------------
    def fit(self, X: Sequence[Any], y: Any, groups: Any = None) -> SNNPNGClassifier:
        """Train the networks, draw the templates and store their strings at every τ.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
            Full training events X_k (§III), raw channels, time-major.
        y : array-like of int, shape (K,)
            1 = give, 0 = keep.
        groups : array-like, optional
            Subject ids; accepted for the runner's uniform interface, not used.

        Returns
        -------
        self
        """
        n_templates, k, _ = self._check_params()
        cfg = self._config()
        events = check_raw_events(X)
        labels = check_labels(y, len(events))
        check_class_counts(labels, k)
        taus = fitted_taus(self.taus)
        seed = resolve_seed(self.random_state)
        extractor, quantizer, bank = fit_snn_front_end(
            events, labels, cfg, channel_names=self.channel_names,
            random_state=seed, n_jobs=self.n_jobs)
        self.feature_extractor_, self.quantizer_, self.bank_ = extractor, quantizer, bank

        indices = draw_templates(labels, n_templates, seed)
        self.template_indices_ = indices
        self.template_labels_ = labels[indices]
        self.template_strings_ = self._strings([events[i] for i in indices], taus)
        self.taus_ = taus
        self._record_input(events, self.channel_names, self.sample_rate_hz)
        return self

    # -- predict -----------------------------------------------------------------------
    def similarities(self, X: Sequence[Any], tau: float | None = None) -> FloatArray:
        """S(q, t): summed string similarity of each observed event with each template.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
            Observed events X_k^τ (already truncated by the caller), raw channels.
        tau : float in (0, 1], optional
            Observed fraction; templates are compared at their prefix of this τ, which
            must be in `taus`. None: τ = 1.

        Returns
        -------
        ndarray of shape (n_events, n_templates_total)
            Values in [0, m]; columns follow `template_indices_`.
        """
        check_fitted(self, _FITTED)
        events = check_raw_events(X, self.n_channels_in_)
        return self._similarities(self._strings(events, np.array([1.0]))[0],
                                  self._resolve_tau(tau))

    def _similarities(self, queries: list[SpikeStrings], tau: float) -> FloatArray:
        """S(q, t) of query strings ([network] SpikeStrings) against the templates at τ."""
        _, _, theta = self._check_params()
        t = int(np.flatnonzero(self.taus_ == tau)[0])
        total = np.zeros((len(queries[0]), self.template_indices_.size))
        for i, strings in enumerate(queries):
            total += similarity_matrix(strings, self.template_strings_[t][i], theta,
                                       n_jobs=self.n_jobs)
        return total

    def class_similarities(self, X: Sequence[Any], tau: float | None = None) -> FloatArray:
        """s_c: mean of the `n_neighbors` largest similarities to templates of class c.

        Returns
        -------
        ndarray of shape (n_events, 2)
            Column c is s_c (0 = keep, 1 = give), in [0, m].
        """
        return self._class_scores(self.similarities(X, tau))

    def _class_scores(self, S: FloatArray) -> FloatArray:
        _, k, _ = self._check_params()
        out = np.zeros((S.shape[0], 2))
        for c in (0, 1):
            block = np.sort(S[:, self.template_labels_ == c], axis=1)[:, ::-1]
            out[:, c] = block[:, :k].mean(axis=1)
        return out

    def _fitted_taus(self) -> np.ndarray:
        check_fitted(self, _FITTED)
        return self.taus_

    def predict_with_proba_taus(self, X: Sequence[Any], taus: Sequence[float]) -> tuple[
            np.ndarray, np.ndarray]:
        """Labels and probabilities of every event's τ-prefix for every τ, in one pass.

        The contract's method (`EarlyPredictionMixin`), overridden only to encode and
        simulate all τ-prefixes of an event together (`_strings`: one transform and one
        trunk simulation per event, docs/methods.md §6); the result equals cutting each
        prefix and calling `predict_proba(X^τ, tau=τ)`.

        Returns
        -------
        labels : ndarray of shape (n_taus, n_events), int
        proba : ndarray of shape (n_taus, n_events, 2)
        """
        events = self._checked_events(X)
        taus_arr = self._checked_taus(taus)
        strings = self._strings(events, taus_arr)
        votes = [self._vote(self._class_scores(self._similarities(strings[t], float(tau))))
                 for t, tau in enumerate(taus_arr)]
        return np.stack([v[0] for v in votes]), np.stack([v[1] for v in votes])

    def _class_evidence(self, X: Sequence[Any], tau: float | None) -> FloatArray:
        # P(give) = s_give / (s_keep + s_give), decision = s_give − s_keep.
        return self.class_similarities(X, tau)

    # -- stored state (model files: cttm.models.persist) -------------------------------
    def model_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """(meta, arrays): front end, networks and the templates' spike strings per τ."""
        from cttm.models._state import input_meta, prefixed

        check_fitted(self, _FITTED)
        arrays = {**prefixed("extractor/", self.feature_extractor_.to_arrays()),
                  **prefixed("quantizer/", self.quantizer_.to_arrays()),
                  **prefixed("bank/", self.bank_.to_arrays()),
                  "taus": np.asarray(self.taus_, dtype=np.float64),
                  "template_indices": np.asarray(self.template_indices_, dtype=np.int64),
                  "template_labels": np.asarray(self.template_labels_, dtype=np.int64)}
        for t, per_network in enumerate(self.template_strings_):
            for i, strings in enumerate(per_network):
                arrays.update(prefixed(f"strings{t}_{i}/", strings.to_arrays()))
        return input_meta(self), arrays

    @classmethod
    def from_model_state(cls, params: dict[str, Any], meta: dict[str, Any],
                         arrays: dict[str, np.ndarray]) -> SNNPNGClassifier:
        """A fitted model from `model_state` output and its parameters (DataError if the
        pieces disagree)."""
        from cttm._validation import stored_array
        from cttm.exceptions import DataError
        from cttm.models._state import restore_inputs, stored_taus, sub_arrays

        model = cls(**params)
        _, k, _ = model._check_params()
        cfg = model._config()
        ex, qu, bank = restore_snn_front_end(arrays, cfg, model.channel_names)
        m = len(ex.selected_names_)
        taus = stored_taus(arrays, fitted_taus(model.taus))
        labels = stored_array(arrays, "template_labels", kind="i", shape=(None,), owner="model")
        n = labels.shape[0]
        indices = stored_array(arrays, "template_indices", kind="i", shape=(n,), owner="model")
        if np.any((labels != 0) & (labels != 1)) or np.any(np.bincount(labels, minlength=2)
                                                           < k):
            raise DataError(f"The stored templates need labels 0/1 and at least "
                            f"n_neighbors={k} of each class.")
        strings = []
        for t in range(taus.size):
            row = []
            for i in range(m):
                s = SpikeStrings.from_arrays(sub_arrays(arrays, f"strings{t}_{i}/"))
                if len(s) != n or s.n_neurons != bank.networks[i].n_neurons:
                    raise DataError(f"The stored spike strings at τ = {taus[t]:g}, network "
                                    f"{i} do not match the {n} templates and the network.")
                row.append(s)
            strings.append(row)
        restore_inputs(model, meta, ex.n_channels_in_)
        model.feature_extractor_, model.quantizer_, model.bank_ = ex, qu, bank
        model.template_indices_ = indices
        model.template_labels_ = labels
        model.template_strings_ = strings
        model.taus_ = taus
        model.classes_ = np.array([0, 1])
        return model
