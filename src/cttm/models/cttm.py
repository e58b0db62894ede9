"""The Cognitive Turn-taking Model classifier (§IV, §V-C) as a scikit-learn estimator.

fit: FeatureExtractor (EWMA, z-score, filter bank, χ² top-m) → PercentileQuantizer
(V = 40 levels) → SNN bank (one STDP-trained network per feature) → NHNF of every
training event at every τ → per τ, a standardised RBF SVM chosen by a grouped grid
search scored by F1(give). Everything is fitted on the events given to `fit` only.

predict: a partial observation X^τ is encoded from its own samples (filters see nothing
after the cut), its responses simulated (all τ of an event in one pass, docs/methods.md §6),
and classified by the SVM of its τ.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

from cttm._types import FloatArray
from cttm._validation import (
    check_choice,
    check_events,
    check_fitted,
    check_fraction,
    check_labels,
    check_taus,
)
from cttm.config import PAPER_TAUS, CTTMConfig
from cttm.descriptors.nhnf import nhnf_from_counts
from cttm.exceptions import ConfigError, DataError
from cttm.models._constraints import Constraint, choice, constraints
from cttm.models._contract import (
    EarlyPredictionMixin,
    FitPiece,
    finite_probabilities,
    resolve_seed,
)
from cttm.models.snn_bank import (
    SNNBank,
    SpikingPrefix,
    checked_sample,
    fit_snn_front_end,
    prefix_levels,
    prefix_lookahead,
    resolve_config,
    restore_snn_front_end,
)
from cttm.models.svm import (
    DEFAULT_NEIGHBOURHOOD,
    DEFAULT_SEARCH,
    RBFSVMState,
    check_neighbourhood,
    fit_rbf_svm,
    search_order,
)

__all__ = ["CTTMClassifier", "CTTMPrefixState"]

_FITTED = ("feature_extractor_", "quantizer_", "bank_", "svms_", "taus_", "n_channels_in_")


def _fit_tau_svms(descriptors: list[np.ndarray], taus: list[float], *, labels: np.ndarray,
                  groups: np.ndarray | None, grid: Any, search: str, inner_folds: int,
                  random_state: int, n_jobs: int, n_blocks: int, n_bins: int,
                  neighbourhood: int = DEFAULT_NEIGHBOURHOOD,
                  progress: Any = None) -> list[tuple[Any, ...]]:
    """The SVM(s) of each τ, in the given order: one per fused block (`n_blocks` blocks of
    `n_bins` columns, or one for the whole descriptor when `n_blocks` is 1).

    The 'path' search starts each τ's search at the previous τ's choice (per block) and
    climbs with `neighbourhood` neighbours; the other searches ignore both. Per τ: (states,
    search records, out-of-fold proba, out-of-fold labels, rows an inner fold tested).
    """
    starts: list[tuple[float, float] | None] = [None] * n_blocks
    out = []
    for k, (H, tau) in enumerate(zip(descriptors, taus, strict=True)):
        blocks = [H] if n_blocks == 1 else [H[:, i * n_bins:(i + 1) * n_bins]
                                            for i in range(n_blocks)]
        states, records, oof_proba, oof_label = [], [], [], None
        tested = np.ones(labels.size, dtype=bool)
        for b, block in enumerate(blocks):
            state, record = fit_rbf_svm(
                block, labels, groups, grid=grid, search=search, inner_folds=inner_folds,
                random_state=random_state, n_jobs=n_jobs, start=starts[b],
                neighbourhood=neighbourhood)
            starts[b] = (record["C"], record["gamma"])
            states.append(state)
            records.append({"tau": float(tau), **{key: record[key] for key in
                                                  ("C", "gamma", "cv", "f1_give_cv",
                                                   "search", "neighbourhood", "points_scored",
                                                   "grid_f1", "c_values", "gamma_values")
                                                  if key in record}})
            oof_proba.append(state.proba_from_decision(record["oof_decision"]))
            oof_label = record["oof_decision"] > 0
            tested &= record["oof_tested"]
        proba = np.mean(oof_proba, axis=0)
        label = oof_label if len(states) == 1 else proba[:, 1] > proba[:, 0]
        out.append((states, records, proba, label, tested))
        if progress is not None:
            progress(k + 1, len(taus))
    return out


class CTTMClassifier(EarlyPredictionMixin, ClassifierMixin, BaseEstimator):
    """Cognitive Turn-taking Model: SNN responses → NHNF → RBF SVM, per τ.

    Parameters
    ----------
    config : CTTMConfig, optional
        Every stage's settings (defaults: the paper's, see `cttm.config`).
    taus : sequence of float
        Observation fractions τ with their own SVM (§V-C: 0.1, …, 1.0).
    grid : {'small', 'paper'} or (C exponents, γ exponents)
        SVM grid. 'paper' is §V-C's 11 × 10 grid; 'small' (default) 4 × 4 points of it
        (C ∈ 2^{−5,−3,−1,1}, γ ∈ 2^{−4,−2,0,2} / D; see `cttm.models.svm.SMALL_GRID`).
    search : {'exhaustive', 'halving', 'path'}
        How the grid is searched (`cttm.models.svm.fit_rbf_svm`): every point on every
        inner fold with all training rows, successive halving, or a path over τ (the
        full grid at the longest τ, then at each shorter τ a hill-climb from the previous
        τ's choice); the default is `cttm.models.svm.DEFAULT_SEARCH`, the exhaustive search
        of the paper (the path loses on real data with CTTM's descriptors; see there).
    neighbourhood : {8, 4}
        The grid neighbours the 'path' search's climb scores around its current point:
        8 (default, with the diagonals) or 4 (sharing its C or its γ). Ignored by the
        other searches.
    per_tau : bool, optional
        One SVM per τ (paper; default from config.evaluation.per_tau_classifier) or one
        SVM trained at τ = 1 for all τ.
    fusion : {'concatenate', 'average'}, optional
        Concatenate the per-feature NHNF into one descriptor and one SVM (default), or one
        SVM per feature with averaged probabilities.
    channel_names : sequence of str, optional
        Names of the M input channels (for the χ² table and messages), recorded so
        predictions can match data by name.
    sample_rate_hz : float, optional
        Rate of the training data, recorded so data at another rate are refused.
    random_state : int or None, default None
        Seed of every random choice (network topologies, neuron maps, presentation order,
        inner CV when stratified). Same seed, same model; None draws a fresh seed, as in
        scikit-learn.
    n_jobs : int
        Threads for STDP training, response simulation and the SVM fits (−1: all cores);
        results do not depend on it.

    Examples
    --------
    >>> from cttm.config import CTTMConfig, TrainingConfig, FeatureConfig
    >>> rng = np.random.default_rng(0)
    >>> X = [rng.normal(size=(12, 3)) + (k % 2) for k in range(24)]
    >>> y = np.arange(24) % 2
    >>> cfg = CTTMConfig(features=FeatureConfig(n_selected=2),
    ...                  training=TrainingConfig(n_presentations=20))
    >>> model = CTTMClassifier(cfg, taus=(0.5, 1.0), random_state=0).fit(X, y)
    >>> model.predict_proba_taus(X[:2], (0.5, 1.0)).shape
    (2, 2, 2)
    """

    _parameter_constraints: ClassVar[dict[str, Constraint]] = constraints(
        "config", "taus", "grid", "search", "neighbourhood", "per_tau", "channel_names",
        "sample_rate_hz", "random_state", "n_jobs",
        fusion=choice(None, "concatenate", "average"))

    def __init__(
        self,
        config: CTTMConfig | None = None,
        *,
        taus: Sequence[float] = PAPER_TAUS,
        grid: Any = "small",
        search: str = DEFAULT_SEARCH,
        neighbourhood: int = DEFAULT_NEIGHBOURHOOD,
        per_tau: bool | None = None,
        fusion: str | None = None,
        channel_names: Sequence[str] | None = None,
        sample_rate_hz: float | None = None,
        random_state: int | None = None,
        n_jobs: int = 1,
    ) -> None:
        self.config = config
        self.taus = taus
        self.grid = grid
        self.search = search
        self.neighbourhood = neighbourhood
        self.per_tau = per_tau
        self.fusion = fusion
        self.channel_names = channel_names
        self.sample_rate_hz = sample_rate_hz
        self.random_state = random_state
        self.n_jobs = n_jobs

    _fitted_attributes = _FITTED

    # -- configuration -----------------------------------------------------------------
    def _config(self) -> CTTMConfig:
        return resolve_config(self.config)

    def _per_tau(self) -> bool:
        return self._config().evaluation.per_tau_classifier if self.per_tau is None \
            else bool(self.per_tau)

    def _fusion(self) -> str:
        value = self._config().evaluation.fusion if self.fusion is None else self.fusion
        return check_choice(value, "fusion", ("concatenate", "average"))

    # -- encoding ----------------------------------------------------------------------
    def _prefix_levels(self, X: list[np.ndarray], taus: np.ndarray) -> list[list[np.ndarray]]:
        """Quantised τ-prefixes, each encoded from its own samples only: [event][τ] (n_τ, m)."""
        return prefix_levels(self.feature_extractor_, self.quantizer_, X, taus)

    def _descriptors(self, X: list[np.ndarray], taus: np.ndarray) -> np.ndarray:
        levels = self._prefix_levels(X, taus)
        return self.bank_.descriptors(
            levels, n_jobs=self.n_jobs,
            progress=lambda d, t: self._report("responses", d, t),
        )

    # -- fit ---------------------------------------------------------------------------
    def fit(self, X: Sequence[Any], y: Any, groups: Any = None) -> CTTMClassifier:
        """Fit every stage on the given (training) events.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
            Full training events X_k (§III).
        y : ndarray of shape (K,)
            1 = give, 0 = keep.
        groups : ndarray of shape (K,), optional
            Subject of each event; the SVM grid search's inner folds never split a subject.
        """
        return self._fit_in_turn(X, y, groups, "SVM search")

    def start_fit(self, X: Sequence[Any], y: Any, groups: Any = None) -> list[FitPiece]:
        """Fit the front end and simulate the training descriptors; return the SVM searches.

        One piece per τ (each τ's search is independent of the others'), or one piece for
        all τ with the 'path' search, whose τ follow each other. `finish_fit` with the
        pieces' results completes the fit; `fit` is exactly that (see
        `EarlyPredictionMixin.start_fit`).
        """
        self._check_parameters()
        cfg = self._config()
        events = check_events(X)
        labels = check_labels(y, len(events))
        if np.unique(labels).size < 2:
            raise DataError("CTTM needs training events of both classes (give and keep).")
        groups_arr = None if groups is None else np.asarray(groups)
        if groups_arr is not None and groups_arr.shape != (len(events),):
            raise DataError(f"groups must have one entry per event ({len(events)}).")
        per_tau = self._per_tau()
        fusion = self._fusion()
        neighbourhood = check_neighbourhood(self.neighbourhood)
        taus = check_taus(self.taus)
        if not per_tau and taus[-1] != 1.0:
            taus = np.append(taus, 1.0)
        self._forget_fit()

        seed = resolve_seed(self.random_state)
        extractor, quantizer, bank = fit_snn_front_end(
            events, labels, cfg, channel_names=self.channel_names,
            random_state=seed, n_jobs=self.n_jobs, report=self._report)
        self.feature_extractor_, self.quantizer_, self.bank_ = extractor, quantizer, bank

        fit_taus = taus if per_tau else np.array([1.0])
        H = self._descriptors(events, fit_taus)
        order = search_order(fit_taus, self.search)
        # The 'path' search walks τ from the longest prefix down, each τ starting from the
        # previous one's (C, γ): one piece in that order; other searches, a piece per τ.
        groups_of_taus = [order] if self.search == "path" else [[t] for t in order]
        options = {"labels": labels, "groups": groups_arr, "grid": self.grid,
                   "search": self.search, "inner_folds": cfg.evaluation.inner_folds,
                   "random_state": seed, "n_jobs": self.n_jobs,
                   "n_blocks": 1 if fusion == "concatenate" else bank.n_features,
                   "n_bins": cfg.descriptor.n_bins, "neighbourhood": neighbourhood}
        self._hold_fit(len(groups_of_taus), (fit_taus, groups_of_taus))
        self.train_descriptors_shape_ = H.shape
        self._record_input(events, self.channel_names, self.sample_rate_hz)
        return [FitPiece(_fit_tau_svms, ([H[t] for t in ts], [float(fit_taus[t]) for t in ts]),
                         options, label=", ".join(f"τ = {fit_taus[t]:g}" for t in ts),
                         steps=len(ts))
                for ts in groups_of_taus]

    def finish_fit(self, results: Sequence[Any]) -> CTTMClassifier:
        """Store the per-τ SVMs that `start_fit`'s pieces fitted (results in piece order)."""
        fit_taus, groups_of_taus = self._resume_fit(results)
        fitted: dict[int, Any] = {}
        for ts, result in zip(groups_of_taus, results, strict=True):
            fitted.update(zip(ts, result, strict=True))
        svms: list[list[RBFSVMState]] = []
        search: list[dict[str, Any]] = []
        inner_labels: list[np.ndarray] = []
        inner_proba: list[np.ndarray] = []
        oof_tested = np.ones(self.train_descriptors_shape_[1], dtype=bool)
        for t in range(fit_taus.size):
            states, records, proba, label, tested = fitted[t]
            svms.append(states)
            search.extend(records)
            inner_proba.append(proba)
            inner_labels.append(label)
            oof_tested &= tested
        # The grid search's out-of-fold predictions: this model's own inner validation.
        self._store_inner_predictions(fit_taus, np.array(inner_labels), np.array(inner_proba),
                                      oof_tested)
        self.svms_ = svms
        self.search_ = search
        self.taus_ = fit_taus
        return self

    # -- predict -----------------------------------------------------------------------
    def _fitted_taus(self) -> np.ndarray | None:
        check_fitted(self, _FITTED)
        return self.taus_ if self._per_tau() else None

    def _svm_index(self, tau: float) -> int:
        """Position of τ's SVM; `tau` is already resolved against the fitted τ."""
        if not self._per_tau():
            return 0
        return int(np.flatnonzero(self.taus_ == tau)[0])

    def _scores_from_descriptors(self, H: np.ndarray, tau: float) -> tuple[np.ndarray,
                                                                             np.ndarray]:
        """(labels, proba) at τ. Labels follow the SVM's sign (its class-weighted boundary),
        as scikit-learn's SVC.predict does, not the argmax of the Platt probabilities: the
        sigmoid re-imposes the class prior and would undo the balanced weighting."""
        states = self.svms_[self._svm_index(tau)]
        if len(states) == 1:
            decision = states[0].decision_function(H)
            return (decision > 0).astype(np.int64), states[0].proba_from_decision(decision)
        B = self.bank_.descriptor.n_bins
        proba = np.mean([s.predict_proba(H[:, i * B:(i + 1) * B])
                         for i, s in enumerate(states)], axis=0)
        return (proba[:, 1] > proba[:, 0]).astype(np.int64), proba

    def _predict_tau(self, X: list[FloatArray], tau: float) -> tuple[np.ndarray, FloatArray]:
        """Encode the observed prefixes as given, simulate them, and apply τ's SVM."""
        H = self._descriptors(X, np.array([1.0]))[0]
        return self._scores_from_descriptors(H, tau)

    def predict_with_proba_taus(self, X: Sequence[Any], taus: Sequence[float]) -> tuple[
            np.ndarray, np.ndarray]:
        """Labels and probabilities of every event's τ-prefix for every τ, in one pass.

        The contract's method (`EarlyPredictionMixin`), overridden only to simulate all τ
        of an event in one run that shares the common prefix (docs/methods.md §6); the
        result equals cutting each prefix and calling `predict_proba(X^τ, tau=τ)`.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
            Full events; each τ-prefix is cut and encoded from its own samples.
        taus : sequence of float

        Returns
        -------
        labels : ndarray of shape (n_taus, n_events), int
            As `predict` at each τ.
        proba : ndarray of shape (n_taus, n_events, 2)
            P(keep), P(give), as `predict_proba` at each τ.
        """
        events = self._checked_events(X)
        taus_arr = self._checked_taus(taus)
        H = self._descriptors(events, taus_arr)
        scores = [self._scores_from_descriptors(H[t], float(tau))
                  for t, tau in enumerate(taus_arr)]
        return np.stack([s[0] for s in scores]), finite_probabilities(
            np.stack([s[1] for s in scores]), self, taus_arr)

    def start_prefix(self) -> CTTMPrefixState:
        """An empty event prefix to extend sample by sample (`CTTMPrefixState`): the
        streaming predictor's exact incremental path."""
        check_fitted(self, _FITTED)
        return CTTMPrefixState(self)

    def responses(self, X: Sequence[Any], feature: int = 0, tau: float = 1.0):
        """The firing maps (RasterBatch) of network `feature` for the τ-prefix of each event."""
        events = self._checked_events(X)
        if isinstance(feature, bool) or not isinstance(feature, int | np.integer) or \
                not 0 <= feature < self.bank_.n_features:
            raise ConfigError(f"The 'feature' parameter must be an int in [0, "
                              f"{self.bank_.n_features}). Got {feature!r}.")
        t = check_fraction(tau, "tau")
        levels = self._prefix_levels(events, np.array([t]))
        return self.bank_.responses(levels, feature, n_jobs=self.n_jobs)

    def fold_info(self) -> dict[str, Any]:
        """What this fit chose: the selected encodings with χ², and each τ's SVM."""
        check_fitted(self, _FITTED)
        ranking = self.feature_extractor_.ranking_
        selected = list(self.feature_extractor_.selected_names_)
        chi2 = {}
        if ranking is not None:
            table = ranking.set_index("name")["chi2"]
            chi2 = {n: float(table[n]) for n in selected if n in table.index}
        return {"selected_features": selected, "chi2": chi2, "svm": self.search_}

    @property
    def bank(self) -> SNNBank:
        check_fitted(self, _FITTED)
        return self.bank_

    # -- stored state (model files: cttm.models.persist) -------------------------------
    def model_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """(meta, arrays): the fitted state as JSON values and named arrays."""
        from cttm.models._state import input_meta, prefixed

        check_fitted(self, _FITTED)
        arrays = {**prefixed("extractor/", self.feature_extractor_.to_arrays()),
                  **prefixed("quantizer/", self.quantizer_.to_arrays()),
                  **prefixed("bank/", self.bank_.to_arrays()),
                  "taus": np.asarray(self.taus_, dtype=np.float64)}
        for t, states in enumerate(self.svms_):
            for j, state in enumerate(states):
                arrays.update(prefixed(f"svm{t}_{j}/", state.to_arrays()))
        meta = {"svm_shape": [len(self.svms_), len(self.svms_[0])], "search": self.search_,
                **input_meta(self)}
        return meta, arrays

    @classmethod
    def from_model_state(cls, params: dict[str, Any], meta: dict[str, Any],
                         arrays: dict[str, np.ndarray]) -> CTTMClassifier:
        """A fitted model from `model_state` output and its parameters (DataError if the
        pieces disagree)."""
        from cttm.models._state import meta_value, restore_inputs, stored_taus, sub_arrays

        model = cls(**params)
        cfg = model._config()
        per_tau, fusion = model._per_tau(), model._fusion()
        ex, qu, bank = restore_snn_front_end(arrays, cfg, model.channel_names)
        m = len(ex.selected_names_)
        taus = check_taus(model.taus)
        if not per_tau and taus[-1] != 1.0:
            taus = np.append(taus, 1.0)
        taus = stored_taus(arrays, taus if per_tau else np.array([1.0]))
        shape = meta_value(meta, "svm_shape", list)
        n_svm = 1 if fusion == "concatenate" else m
        if shape != [taus.size, n_svm]:
            raise DataError(f"The stored model has {shape} SVMs; its τ grid and fusion need "
                            f"{[taus.size, n_svm]}.")
        width = cfg.descriptor.n_bins * (m if fusion == "concatenate" else 1)
        svms = []
        for t in range(taus.size):
            row = [RBFSVMState.from_arrays(sub_arrays(arrays, f"svm{t}_{j}/"))
                   for j in range(n_svm)]
            if any(s.mean.shape[0] != width for s in row):
                raise DataError(f"The stored SVMs at τ = {taus[t]:g} do not take "
                                f"{width}-dimensional descriptors.")
            svms.append(row)
        search = meta_value(meta, "search", list)
        restore_inputs(model, meta, ex.n_channels_in_)
        model.feature_extractor_, model.quantizer_, model.bank_ = ex, qu, bank
        model.svms_ = svms
        model.search_ = search
        model.taus_ = taus
        model.classes_ = np.array([0, 1])
        return model


class CTTMPrefixState:
    """A growing event prefix of a fitted CTTM, extended one sample at a time.

    `extend` appends a sample; `predict_proba` gives P(keep), P(give) of the prefix held,
    equal bit for bit to ``model.predict_proba([prefix], tau=τ)[0]`` (the tests check
    it), without simulating the prefix from the onset again. The front end is causal
    (docs/methods.md §2): a sample's levels are final once `lookahead` later samples have
    arrived (the filters' reach after a sample: 2 with centred filters, 0 with
    ``filter_alignment="causal"``). Each network keeps its state after the final samples
    (`cttm.snn.simulate.advance_response`); a prediction copies it and runs only the
    samples not yet final and the silent tail (docs/methods.md §6), so its cost does not
    grow with the prefix's length in the simulator. The prefix's encodings are computed
    by the model's own extractor and quantiser from the samples held (n ≤ the streaming
    model's cap), and the levels the networks took are checked against them at every
    sample: a front end that changed one would restart the networks from rest.

    Parameters
    ----------
    model : CTTMClassifier
        Fitted.

    Attributes
    ----------
    n_samples : int
        Samples in the prefix.
    lookahead : int
        Samples after a sample before its levels are final.
    n_restarts : int
        Times a level the networks took changed (0 with this package's front end).
    """

    def __init__(self, model: CTTMClassifier) -> None:
        check_fitted(model, _FITTED)
        self.model = model
        self._spiking = SpikingPrefix(model.feature_extractor_, model.quantizer_, model.bank_,
                                      prefix_lookahead(model._config()))
        self._samples: list[np.ndarray] = []
        self._descriptor: np.ndarray | None = None

    @property
    def lookahead(self) -> int:
        return self._spiking.lookahead

    @property
    def n_restarts(self) -> int:
        return self._spiking.n_restarts

    def clear(self) -> None:
        """Forget every sample: an empty prefix again (the memory is kept)."""
        self._samples = []
        self._descriptor = None
        self._spiking.clear()

    @property
    def n_samples(self) -> int:
        return len(self._samples)

    def extend(self, sample: Any) -> None:
        """Append one sample of shape (M,), in the model's channel order."""
        self._samples.append(checked_sample(sample, self.model.n_channels_in_))
        spiking = self._spiking
        spiking.update(np.vstack(self._samples))
        counts = spiking.counts()
        # one row per network, laid side by side as the bank's descriptors are
        self._descriptor = nhnf_from_counts(
            counts, np.full(counts.shape[0], spiking.duration_ms),
            self.model.bank_.descriptor.n_bins).reshape(1, -1)

    def predict_proba(self, tau: float | None = None) -> np.ndarray:
        """P(keep), P(give) of the prefix held at τ's readout, shape (2,)."""
        if self._descriptor is None:
            raise DataError("The prefix is empty: extend it by a sample first.")
        t = self.model._resolve_tau(tau)
        _, proba = self.model._scores_from_descriptors(self._descriptor, t)
        return finite_probabilities(proba, self.model)[0]
