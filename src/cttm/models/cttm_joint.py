"""CTTM-joint: spiking responses and prefix statistics in one logistic readout per τ.

A variant designed before it was run (docs/ablation.md, "The next variant, designed before
it is run: `cttm-joint`"), to ask whether the network adds anything to simple statistics
of the observed prefix:

- two of CTTM's front ends (features → quantiser → m STDP-trained networks, the paper's
  settings): an *early* one whose z-score and χ² selection are fitted on the training
  events' prefixes at τ ∈ {0.1, 0.2, 0.3} pooled, which encodes every τ ≤ 0.3, and the
  paper's whole-event one, which encodes every τ > 0.3;
- the descriptor of a τ-prefix is the NHNF of its responses (B per network) followed by
  prefix-lr's statistics of every raw channel of the same prefix (mean, standard
  deviation, last value, last − first after the same smoothing and z-score), every
  column z-scored on the training events;
- per τ a balanced L2 logistic regression, its C ∈ {0.01, 0.1, 1, 10} chosen by grouped
  inner CV on the training subjects, scored by macro-F1.

Everything fitted (both front ends, the statistics' smoothing and z-score, every readout
and its C) sees the events passed to `fit` only, and a prefix's descriptor is computed from
its own samples.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

from cttm._validation import check_events, check_fitted, check_labels, check_taus
from cttm.config import PAPER_TAUS, CTTMConfig
from cttm.exceptions import CTTMError, DataError
from cttm.features.extractor import FeatureExtractor
from cttm.models._constraints import Constraint, constraints
from cttm.models._contract import (
    EarlyPredictionMixin,
    FitPiece,
    finite_probabilities,
    resolve_seed,
)
from cttm.models.cttm_plus import (
    descriptor_views,
    fit_front_end,
    front_config,
    labels_proba_from_decision,
    logistic_readout,
)
from cttm.models.prefix_lr import LogisticState, raw_channel_extractor, statistics_rows
from cttm.models.snn_bank import SpikingFrontEnd, resolve_config

__all__ = ["EARLY_TAUS", "JOINT_C_VALUES", "CTTMJointClassifier"]

EARLY_TAUS = (0.1, 0.2, 0.3)  # the prefixes the early front end's χ² selection is fitted on
JOINT_C_VALUES = (0.01, 0.1, 1.0, 10.0)  # the readout's candidate inverse L2 strengths
# Two τ closer than this are the same τ (0.1 + 0.2 is the fitted 0.3).
_TAU_TOLERANCE = 1e-9

_FITTED = ("early_front_", "paper_front_", "statistics_extractor_", "readouts_", "choices_",
           "taus_", "early_taus_")


def _early_taus_ok(value: Any) -> bool:
    # False (not check_taus's own message) so that the error names 'early_taus'.
    try:
        return len(check_taus(value)) <= 100
    except CTTMError:
        return False


def _fit_tau(H: np.ndarray, labels: np.ndarray, groups: np.ndarray | None, *,
             inner_folds: int, random_state: int,
             progress: Any = None) -> tuple[LogisticState, dict[str, Any]]:
    """One τ's readout: `logistic_readout` over `JOINT_C_VALUES` (a fit piece)."""
    result = logistic_readout(H, labels, groups, inner_folds, random_state,
                              c_values=JOINT_C_VALUES)
    if progress is not None:
        progress(1, 1)
    return result


class CTTMJointClassifier(EarlyPredictionMixin, ClassifierMixin, BaseEstimator):
    """CTTM-joint: early and whole-event spiking front ends, NHNF ⊕ prefix statistics,
    a balanced logistic regression per τ with C chosen by grouped inner CV.

    Parameters
    ----------
    config : CTTMConfig, optional
        Stage settings of both front ends (the paper's by default: m = 10, V = 40, 250
        neurons, STDP, B = 50, …); its ``preprocess`` also smooths the statistics'
        channels, and ``evaluation.inner_folds`` is the number of inner folds (5).
    taus : sequence of float
        Observation fractions τ with their own readout.
    early_taus : sequence of float
        The τ whose training prefixes, pooled, fit the early front end's z-score and χ²
        selection (default 0.1, 0.2, 0.3). The early front end encodes every τ up to
        max(early_taus), the paper's whole-event front end every larger τ.
    channel_names : sequence of str, optional
    sample_rate_hz : float, optional
        Rate of the training data, recorded as `sample_rate_hz_` (checked by
        `column_order`).
    random_state : int or None
        Seed of both banks (each front end's network i has the i-th child seed, as in
        CTTM) and of the inner folds when there are no groups; None draws a fresh seed.
    n_jobs : int
        Threads for STDP and response simulation.

    Attributes
    ----------
    early_front_, paper_front_ : SpikingFrontEnd
    statistics_extractor_ : FeatureExtractor
        The identity encodings of every raw channel (EWMA + training z-score).
    readouts_ : list of LogisticState, one per τ
        Each holds the training events' column means and standard deviations (the
        z-score) and the regression's coefficients.
    choices_ : list of dict
        Per τ: the front end used, the chosen C and every C's inner-CV macro-F1.
    taus_ : ndarray
    """

    _parameter_constraints: ClassVar[dict[str, Constraint]] = constraints(
        "config", "taus", "channel_names", "sample_rate_hz", "random_state", "n_jobs",
        early_taus=Constraint(_early_taus_ok, "a sequence of at most 100 strictly "
                                              "increasing τ in (0, 1]"))

    def __init__(
        self,
        config: CTTMConfig | None = None,
        *,
        taus: Sequence[float] = PAPER_TAUS,
        early_taus: Sequence[float] = EARLY_TAUS,
        channel_names: Sequence[str] | None = None,
        sample_rate_hz: float | None = None,
        random_state: int | None = None,
        n_jobs: int = 1,
    ) -> None:
        self.config = config
        self.taus = taus
        self.early_taus = early_taus
        self.channel_names = channel_names
        self.sample_rate_hz = sample_rate_hz
        self.random_state = random_state
        self.n_jobs = n_jobs

    _fitted_attributes = _FITTED

    # -- fit -----------------------------------------------------------------------------
    def fit(self, X: Sequence[Any], y: Any, groups: Any = None) -> CTTMJointClassifier:
        """Fit both front ends, the statistics' extractor and one readout per τ.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
            Full training events X_k.
        y : ndarray of shape (K,)
            1 = give, 0 = keep.
        groups : ndarray of shape (K,), optional
            Subjects: inner folds never split one.
        """
        return self._fit_in_turn(X, y, groups, "readout choice")

    def start_fit(self, X: Sequence[Any], y: Any, groups: Any = None) -> list[FitPiece]:
        """Fit the front ends and the statistics and compute the training descriptors;
        return one piece per τ (that τ's inner-CV choice of C and refit). `finish_fit`
        with their results completes the fit; `fit` is exactly that. Parameters as in
        `fit`."""
        self._check_parameters()
        cfg = resolve_config(self.config)
        events = check_events(X)
        labels = check_labels(y, len(events))
        if np.unique(labels).size < 2:
            raise DataError("CTTM-joint needs training events of both classes (give and "
                            "keep).")
        groups_arr = None if groups is None else np.asarray(groups)
        if groups_arr is not None and groups_arr.shape != (len(events),):
            raise DataError(f"groups must have one entry per event ({len(events)}).")
        taus = check_taus(self.taus)
        early_taus = check_taus(self.early_taus)
        names = None if self.channel_names is None else list(self.channel_names)
        seed = resolve_seed(self.random_state)
        self._forget_fit()
        m = cfg.features.n_selected
        self._report("features + STDP", 0, 2)
        early = fit_front_end(events, labels, cfg, n_features=m, selection_taus=early_taus,
                              channel_names=names, random_state=seed, n_jobs=self.n_jobs)
        self._report("features + STDP", 1, 2)
        paper = fit_front_end(events, labels, cfg, n_features=m, selection_taus=None,
                              channel_names=names, random_state=seed, n_jobs=self.n_jobs)
        self._report("features + STDP", 2, 2)
        statistics = raw_channel_extractor(cfg.preprocess, events[0].shape[1], names)
        statistics.fit(events, labels)
        H = self._descriptors(events, taus, early, paper, statistics, float(early_taus[-1]),
                              cut=True, report=True)
        common = {"inner_folds": cfg.evaluation.inner_folds, "random_state": seed}
        self._hold_fit(taus.size, (early, paper, statistics, taus, early_taus, len(events)))
        self._record_input(events, names, self.sample_rate_hz)
        return [FitPiece(_fit_tau, (H[t], labels, groups_arr), common,
                         label=f"logistic readout at τ = {tau:g}")
                for t, tau in enumerate(taus)]

    def finish_fit(self, results: Sequence[Any]) -> CTTMJointClassifier:
        """Store the per-τ readouts that `start_fit`'s pieces fitted (in piece order)."""
        early, paper, statistics, taus, early_taus, n_events = self._resume_fit(results)
        switch = float(early_taus[-1])
        readouts, choices, inner_labels, inner_proba = [], [], [], []
        inner_tested = np.ones(n_events, dtype=bool)
        for tau, (state, record) in zip(taus, results, strict=True):
            readouts.append(state)
            choices.append({"tau": float(tau), "front": _front_name(float(tau), switch),
                            "C": float(record["C"]), "macro_f1_cv": record["macro_f1_cv"],
                            "scores_cv": [float(s) for s in record["scores_cv"]]})
            lab, prob = labels_proba_from_decision(state, record["oof_decision"])
            inner_labels.append(lab)
            inner_proba.append(prob)
            inner_tested &= record["oof_tested"]
        self.early_front_ = early
        self.paper_front_ = paper
        self.statistics_extractor_ = statistics
        self.readouts_ = readouts
        self.choices_ = choices
        self.taus_ = taus
        self.early_taus_ = early_taus
        # The chosen C's out-of-fold predictions: this model's own inner validation.
        self._store_inner_predictions(taus, np.array(inner_labels), np.array(inner_proba),
                                      inner_tested)
        return self

    # -- descriptors ---------------------------------------------------------------------
    def _descriptors(self, events: list[np.ndarray], taus: np.ndarray,
                     early: SpikingFrontEnd, paper: SpikingFrontEnd,
                     statistics: FeatureExtractor, switch: float, *, cut: bool,
                     report: bool = False) -> list[np.ndarray]:
        """NHNF ⊕ statistics of each τ, [τ] (n_events, m·B + 4·M), not z-scored.

        `cut`: cut each τ-prefix from the full `events` (each encoded from its own samples:
        `SpikingFrontEnd.prefix_levels`, `FeatureExtractor.transform_prefixes`); otherwise
        `events` are already-cut prefixes and all of `taus` name the one τ they were cut
        at.
        """
        out: list[np.ndarray | None] = [None] * taus.size
        for front, rows in ((early, [t for t, tau in enumerate(taus)
                                     if _is_early(float(tau), switch)]),
                            (paper, [t for t, tau in enumerate(taus)
                                     if not _is_early(float(tau), switch)])):
            if not rows:
                continue
            cut_taus = taus[rows] if cut else np.array([1.0])
            progress = (lambda d, t: self._report("responses", d, t)) if report else None
            nhnf = descriptor_views(front, events, cut_taus, ["nhnf"], n_jobs=self.n_jobs,
                                    progress=progress)["nhnf"]
            encoded = statistics.transform_prefixes(events, cut_taus)
            for r, t in enumerate(rows):
                k = r if cut else 0
                out[t] = np.hstack([nhnf[k], statistics_rows(encoded[k])])
        return out  # type: ignore[return-value]

    def joint_descriptors(self, X: Sequence[Any], taus: Sequence[float]) -> np.ndarray:
        """The descriptors the readouts take, before their z-score: for each τ-prefix of
        each full event, the NHNF of its responses in the front end of τ (m·B columns)
        followed by its prefix statistics (4·M: mean, sd, last, last − first of every
        channel). Shape (n_taus, n_events, m·B + 4·M)."""
        events = self._checked_events(X)
        taus_arr = self._checked_taus(taus)
        return np.stack(self._descriptors(events, taus_arr, self.early_front_,
                                          self.paper_front_, self.statistics_extractor_,
                                          self._switch(), cut=True))

    # -- prediction ----------------------------------------------------------------------
    def _fitted_taus(self) -> np.ndarray:
        check_fitted(self, _FITTED)
        return self.taus_

    def _switch(self) -> float:
        return float(self.early_taus_[-1])

    def _position(self, tau: float) -> int:
        return int(np.flatnonzero(np.abs(self.taus_ - tau) <= _TAU_TOLERANCE)[0])

    def _labels_proba(self, H: list[np.ndarray], taus: np.ndarray) -> tuple[np.ndarray,
                                                                          np.ndarray]:
        labels = np.zeros((taus.size, H[0].shape[0]), dtype=np.int64)
        proba = np.zeros((taus.size, H[0].shape[0], 2))
        for t, tau in enumerate(taus):
            state = self.readouts_[self._position(float(tau))]
            labels[t], proba[t] = labels_proba_from_decision(state,
                                                             state.decision_function(H[t]))
        return labels, proba

    def predict_with_proba_taus(self, X: Sequence[Any], taus: Sequence[float]) -> tuple[
            np.ndarray, np.ndarray]:
        """Labels (n_taus, n_events) and P(keep), P(give) (n_taus, n_events, 2) of every
        event's τ-prefix.

        The contract's method (`EarlyPredictionMixin`), overridden only to simulate all τ
        of an event served by one front end in one pass; each prefix is still cut and
        encoded from its own samples, so the result equals `_predict_tau` on the cut
        prefixes.
        """
        events = self._checked_events(X)
        taus_arr = self._checked_taus(taus)
        H = self._descriptors(events, taus_arr, self.early_front_, self.paper_front_,
                              self.statistics_extractor_, self._switch(), cut=True)
        labels, proba = self._labels_proba(H, taus_arr)
        return labels, finite_probabilities(proba, self, taus_arr)

    def _predict_tau(self, X: list[np.ndarray], tau: float) -> tuple[np.ndarray, np.ndarray]:
        """(labels, proba) of already-cut, validated prefixes with the readout of τ."""
        taus = np.array([tau])
        H = self._descriptors(X, taus, self.early_front_, self.paper_front_,
                              self.statistics_extractor_, self._switch(), cut=False)
        labels, proba = self._labels_proba(H, taus)
        return labels[0], proba[0]

    def fold_info(self) -> dict[str, Any]:
        """Both front ends' selected encodings and each τ's front end and C."""
        check_fitted(self, _FITTED)
        return {"selected_features": {
                    "early": list(self.early_front_.extractor.selected_names_),
                    "paper": list(self.paper_front_.extractor.selected_names_)},
                "choices": [dict(c) for c in self.choices_]}

    def front_end(self, tau: float = 1.0) -> SpikingFrontEnd:
        """The fitted front end that encodes prefixes at `tau`: the early one up to
        max(early_taus), the paper's above."""
        check_fitted(self, _FITTED)
        t = self._resolve_tau(tau)
        return self.early_front_ if _is_early(t, self._switch()) else self.paper_front_

    # -- stored state (model files: cttm.models.persist) -------------------------------
    def model_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """(meta, arrays): both front ends, the statistics' extractor, each τ's readout."""
        from cttm.models._state import input_meta, prefixed

        check_fitted(self, _FITTED)
        arrays = {"taus": np.asarray(self.taus_, dtype=np.float64),
                  "early_taus": np.asarray(self.early_taus_, dtype=np.float64),
                  **prefixed("early/", self.early_front_.to_arrays()),
                  **prefixed("paper/", self.paper_front_.to_arrays()),
                  **prefixed("statistics/", self.statistics_extractor_.to_arrays())}
        for t, state in enumerate(self.readouts_):
            arrays.update(prefixed(f"readout{t}/", state.to_arrays()))
        return {"choices": self.choices_, **input_meta(self)}, arrays

    @classmethod
    def from_model_state(cls, params: dict[str, Any], meta: dict[str, Any],
                         arrays: dict[str, np.ndarray]) -> CTTMJointClassifier:
        """A fitted model from `model_state` output and its parameters (DataError if the
        pieces disagree): each readout must take the m·B + 4·M columns its front end and
        the statistics give, and each τ's choice must name the front end of that τ."""
        from cttm._validation import stored_array
        from cttm.models._state import meta_value, restore_inputs, stored_taus, sub_arrays

        model = cls(**params)
        model._check_parameters()
        cfg = resolve_config(model.config)
        taus = stored_taus(arrays, check_taus(model.taus))
        early_taus = stored_array(arrays, "early_taus", kind="f", shape=(None,),
                                  finite=True, owner="model")
        expected = check_taus(model.early_taus)
        if early_taus.shape != expected.shape or not np.allclose(early_taus, expected,
                                                                 rtol=0, atol=1e-12):
            raise DataError(f"The stored early τ {early_taus.tolist()} differ from the "
                            f"'early_taus' parameter, {expected.tolist()}.")
        names = None if model.channel_names is None else list(model.channel_names)
        front_cfg = front_config(cfg, cfg.features.n_selected)
        early = SpikingFrontEnd.from_arrays(sub_arrays(arrays, "early/"), front_cfg, names)
        paper = SpikingFrontEnd.from_arrays(sub_arrays(arrays, "paper/"), front_cfg, names)
        channels = stored_array(arrays, "statistics/channels", kind="U", shape=(None,),
                                owner="feature extractor")
        spec = raw_channel_extractor(cfg.preprocess, channels.shape[0], names)
        statistics = FeatureExtractor.from_arrays(sub_arrays(arrays, "statistics/"),
                                                  **spec.get_params())
        n_channels = statistics.n_channels_in_
        if {early.extractor.n_channels_in_, paper.extractor.n_channels_in_} != {n_channels}:
            raise DataError("The stored front ends and statistics were fitted on different "
                            "channel counts.")
        choices = meta_value(meta, "choices", list)
        if len(choices) != taus.size:
            raise DataError(f"The stored model has {len(choices)} readout choices for "
                            f"{taus.size} τ.")
        switch = float(early_taus[-1])
        states = []
        for t, choice in enumerate(choices):
            where = f"τ = {taus[t]:g}"
            if not isinstance(choice, dict):
                raise DataError(f"The stored readout choice at {where} is not an object.")
            front_name = meta_value(choice, "front", str)
            C = meta_value(choice, "C", float)
            if meta_value(choice, "tau", float) != taus[t] or \
                    front_name != _front_name(float(taus[t]), switch) or \
                    C not in JOINT_C_VALUES:
                raise DataError(f"The stored readout choice at {where} (front end "
                                f"{front_name!r}, C {C!r}) is not this model's: τ up to "
                                f"{switch:g} use the early front end, and C is one of "
                                f"{list(JOINT_C_VALUES)}.")
            state = LogisticState.from_arrays(sub_arrays(arrays, f"readout{t}/"))
            front = early if front_name == "early" else paper
            width = front.n_features * cfg.descriptor.n_bins + 4 * n_channels
            if state.mean.shape[0] != width:
                raise DataError(f"The stored readout at {where} takes "
                                f"{state.mean.shape[0]} columns; its front end and the "
                                f"statistics give {width}.")
            states.append(state)
        restore_inputs(model, meta, n_channels)
        model.early_front_ = early
        model.paper_front_ = paper
        model.statistics_extractor_ = statistics
        model.readouts_ = states
        model.choices_ = choices
        model.taus_ = taus
        model.early_taus_ = early_taus
        return model


def _is_early(tau: float, switch: float) -> bool:
    return tau <= switch + _TAU_TOLERANCE


def _front_name(tau: float, switch: float) -> str:
    return "early" if _is_early(tau, switch) else "paper"
