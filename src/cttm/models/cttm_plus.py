"""CTTM+ : the paper's spiking pipeline with prefix-aware selection and inner-CV choices.

The ablation (docs/ablation.md) changes one thing at a time in the paper's CTTM; this module
holds those building blocks and the variant that combines what helps:

- **selection** of the m encodings by χ² over whole events (paper), over the training
  events' τ-prefixes pooled over the fitted τ (`"prefixes"`), or over each τ's prefixes
  with one front end per τ (`"per-tau"`);
- **descriptors** of each network's response to a prefix: the NHNF (paper), the NHNF
  without the 50 ms silent tail, time-binned firing (the NHNF of each of W equal windows
  of the response), or the NHNF of the stimulated input neurons themselves (no network);
- **readouts**: the paper's RBF SVM scored by F1(give), the same SVM scored by macro-F1,
  or a balanced logistic regression;
- **m** and the descriptor/readout pair chosen per τ by grouped inner cross-validation
  on the training subjects only.

`CTTMPlusClassifier` with one candidate each reproduces a single ablation row; its defaults
are the improved variant `cttm-plus`. Everything it fits (z-score, χ² ranking, quantiser
fences, STDP weights, readouts, every choice) sees the events passed to `fit` only.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import f1_score

import cttm.models._constraints as con
from cttm._validation import check_events, check_fitted, check_labels, check_taus
from cttm.config import PAPER_TAUS, CTTMConfig
from cttm.descriptors.nhnf import nhnf_from_counts
from cttm.encoding.quantize import PercentileQuantizer
from cttm.exceptions import ConfigError, DataError
from cttm.features.extractor import FeatureExtractor
from cttm.models._constraints import Constraint, constraints, int_in, one_or_more
from cttm.models._contract import (
    EarlyPredictionMixin,
    FitPiece,
    finite_probabilities,
    resolve_seed,
)
from cttm.models.prefix_lr import LogisticState
from cttm.models.snn_bank import (
    SNNBank,
    SpikingFrontEnd,
    SpikingPrefix,
    checked_sample,
    prefix_lookahead,
    resolve_config,
    train_snn_bank,
)
from cttm.models.svm import (
    DEFAULT_NEIGHBOURHOOD,
    PLUS_SEARCH,
    SEARCHES,
    RBFSVMState,
    check_neighbourhood,
    fit_rbf_svm,
    inner_splits,
    search_order,
)

__all__ = [
    "DESCRIPTORS",
    "READOUTS",
    "SELECTIONS",
    "CTTMPlusClassifier",
    "CTTMPlusPrefixState",
    "SpikingFrontEnd",
    "choose_readout",
    "descriptor_views",
    "descriptor_width",
    "input_view",
    "fit_front_end",
    "front_config",
    "fit_readout",
    "labels_proba_from_decision",
    "logistic_readout",
    "pick_readout",
    "readout_labels_proba",
    "response_views",
]

DESCRIPTORS = ("nhnf", "nhnf-no-tail", "windowed", "input")
READOUTS = ("svm", "svm-macro", "lr")
SELECTIONS = ("events", "prefixes", "per-tau")
LR_C_VALUES = (0.01, 0.1, 1.0)  # inverse L2 strengths the logistic readout's inner CV tries

_FITTED = ("fronts_", "choices_", "readouts_", "taus_")


# -- front end ---------------------------------------------------------------------------
def front_config(config: CTTMConfig, n_features: int) -> CTTMConfig:
    """`config` with m = `n_features` encodings selected: what a front end is fitted with."""
    return dataclasses.replace(
        config, features=dataclasses.replace(config.features, n_selected=int(n_features)))


def fit_front_end(
    events: list[np.ndarray],
    labels: np.ndarray,
    config: CTTMConfig,
    *,
    n_features: int,
    selection_taus: np.ndarray | None = None,
    channel_names: Sequence[str] | None = None,
    random_state: int = 0,
    n_jobs: int = 1,
) -> SpikingFrontEnd:
    """Fit the extractor, quantiser and bank on training events.

    With `selection_taus` None this is exactly CTTM's front end (`fit_snn_front_end`) with
    m = `n_features`: z-score and χ² on whole events. Otherwise the z-score and the χ²
    ranking are fitted on the events' τ-prefixes pooled over `selection_taus`, so that an
    encoding is chosen for what its first samples say, not for what the end of the event
    says. Network i has the i-th child seed whatever m is, so the first k networks of a
    bank of m > k equal the bank of k.
    """
    extractor = FeatureExtractor(config.preprocess, front_config(config, n_features).features,
                                 channel_names)
    if selection_taus is None:
        extractor.fit(events, labels)
    else:
        # The pooled τ-prefixes' fit, without filtering each prefix from scratch.
        extractor.fit_prefixes(events, labels, selection_taus)
    features = extractor.transform(events)
    quantizer = PercentileQuantizer.from_config(
        config.quantize, feature_names=list(extractor.selected_names_))
    quantizer.fit(features)
    training = config.training
    longest_ms = max(x.shape[0] for x in events) * config.quantize.sample_period_ms
    if longest_ms > training.presentation_ms:
        # A slower input clock needs longer presentations: input, then the silent tail.
        training = dataclasses.replace(
            training, presentation_ms=longest_ms + config.descriptor.tail_ms)
    bank = train_snn_bank(
        quantizer.transform(features), network=config.network, stdp=config.stdp,
        training=training, quantize=config.quantize, descriptor=config.descriptor,
        random_state=random_state, n_jobs=n_jobs,
    )
    return SpikingFrontEnd(extractor=extractor, quantizer=quantizer, bank=bank)


# -- descriptors -------------------------------------------------------------------------
def descriptor_width(kind: str, n_bins: int, n_windows: int) -> int:
    """D_kind: columns per network of a descriptor (B, or W·B for "windowed")."""
    return n_bins * (n_windows if kind == "windowed" else 1)


def _windowed(spikes: np.ndarray, durations: np.ndarray, n_neurons: int, n_bins: int,
              n_windows: int) -> np.ndarray:
    """Per response: the NHNF of each of `n_windows` equal windows, (R, W·B)."""
    R = durations.shape[0]
    edges = (np.arange(n_bins + 1) * n_neurons) // n_bins
    bin_of_neuron = np.searchsorted(edges, np.arange(n_neurons), side="right") - 1
    r, t, neuron = spikes[:, 0], spikes[:, 1], spikes[:, 2]
    w = np.minimum((t * n_windows) // durations[r], n_windows - 1)
    flat = (r * n_windows + w) * n_bins + bin_of_neuron[neuron]
    counts = np.bincount(flat, minlength=R * n_windows * n_bins).reshape(R, n_windows * n_bins)
    return counts / (durations[:, None] / n_windows)


def _input_counts(levels: Sequence[np.ndarray], level_neurons: np.ndarray,
                  n_neurons: int) -> np.ndarray:
    """Per input: how often each neuron is stimulated by its level sequence, (R, N)."""
    out = np.zeros((len(levels), n_neurons))
    for k, q in enumerate(levels):
        stimulated = level_neurons[np.asarray(q, dtype=np.int64)].ravel()
        out[k] = np.bincount(stimulated, minlength=n_neurons)
    return out


def descriptor_views(
    front: SpikingFrontEnd,
    X: list[np.ndarray],
    taus: np.ndarray,
    kinds: Sequence[str],
    *,
    n_windows: int = 4,
    n_jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, np.ndarray]:
    """Every requested descriptor of every τ-prefix of every event, from one simulation.

    Returns
    -------
    dict kind → ndarray of shape (n_taus, n_events, m · D_kind)
        Feature-major blocks, so the first k·D_kind columns are the descriptor of the
        first k networks. D = B for the NHNF kinds, W·B for "windowed".
    """
    unknown = [k for k in kinds if k not in DESCRIPTORS]
    if unknown:
        raise ConfigError(f"Unknown descriptor(s) {unknown}; known: {', '.join(DESCRIPTORS)}.")
    bank = front.bank
    B = bank.descriptor.n_bins
    tail = bank.descriptor.tail_ms
    levels = front.prefix_levels(X, taus)
    n_ev, n_tau = len(X), taus.size
    width = {k: descriptor_width(k, B, n_windows) for k in kinds}
    out = {k: np.zeros((n_tau, n_ev, bank.n_features * width[k])) for k in kinds}
    needs_network = any(k != "input" for k in kinds)
    for i in range(bank.n_features):
        if needs_network:
            batch = bank.responses(levels, i, n_jobs=n_jobs)
            ev, pre = batch.event_index, batch.prefix_index
            views = response_views(kinds, batch.spikes, batch.counts(), batch.durations_ms,
                                   batch.n_neurons, B, tail, n_windows)
            for k, h in views.items():
                out[k][pre, ev, i * width[k]:(i + 1) * width[k]] = h
        if "input" in kinds:
            flat = [np.asarray(levels[e][t])[:, i] for e in range(n_ev) for t in range(n_tau)]
            h = input_view(flat, bank, i).reshape(n_ev, n_tau, B)
            out["input"][:, :, i * B:(i + 1) * B] = h.transpose(1, 0, 2)
        if progress is not None:
            progress(i + 1, bank.n_features)
    return out


def response_views(kinds: Sequence[str], spikes: np.ndarray, counts: np.ndarray,
                   durations: np.ndarray, n_neurons: int, n_bins: int, tail_ms: int,
                   n_windows: int) -> dict[str, np.ndarray]:
    """The network descriptors of R responses of one network, kind → (R, D_kind).

    `spikes` (K, 3) = (response, t_ms, neuron), `counts` (R, N) their per-neuron counts,
    `durations` (R,) each response's T. The one definition of each kind, for a batch of
    simulated responses and for a streamed prefix's (`CTTMPlusPrefixState`).
    """
    out = {}
    R = durations.shape[0]
    for k in kinds:
        if k == "nhnf":
            out[k] = nhnf_from_counts(counts, durations, n_bins)
        elif k == "nhnf-no-tail":
            keep = spikes[:, 1] < (durations - tail_ms)[spikes[:, 0]]
            s = spikes[keep]
            c = np.bincount(s[:, 0] * n_neurons + s[:, 2], minlength=R * n_neurons)
            out[k] = nhnf_from_counts(c.reshape(R, n_neurons),
                                      np.maximum(durations - tail_ms, 1), n_bins)
        elif k == "windowed":
            out[k] = _windowed(spikes, durations, n_neurons, n_bins, n_windows)
    return out


def input_view(levels: Sequence[np.ndarray], bank: SNNBank, feature: int) -> np.ndarray:
    """The 'input' descriptor of network `feature` for each level sequence, (R, B): the
    NHNF of the stimulated input neurons over the input and the tail."""
    n_neurons = bank.networks[feature].n_neurons
    counts = _input_counts(levels, bank.level_neurons[feature], n_neurons)
    dur = np.array([q.shape[0] * bank.sample_period_ms + bank.descriptor.tail_ms
                    for q in levels])
    return nhnf_from_counts(counts, dur, bank.descriptor.n_bins)


# -- readouts ----------------------------------------------------------------------------
def _fit_logistic(Z: np.ndarray, y: np.ndarray, C: float) -> LogisticRegression:
    return LogisticRegression(C=C, class_weight="balanced", max_iter=2000).fit(Z, y)


def logistic_readout(H: np.ndarray, y: np.ndarray, groups: np.ndarray | None,
                     inner_folds: int, random_state: int,
                     c_values: Sequence[float] = LR_C_VALUES) -> tuple[LogisticState,
                                                                       dict[str, Any]]:
    """A balanced L2 logistic regression on the z-scored columns of H, its C chosen by
    grouped inner CV.

    Every column is z-scored with the given events' mean and standard deviation (a
    constant column keeps scale 1); each C of `c_values` is scored by the mean macro-F1
    over the inner folds (`cttm.models.svm.inner_splits`: GroupKFold over `groups`) that
    hold both classes in training; the best (ties: the first, i.e. the strongest
    regularisation when `c_values` rises) is refitted on all given events.

    Returns
    -------
    state : LogisticState
    record : dict
        ``C``, ``macro_f1_cv`` (the chosen C's score), ``scores_cv`` (one per C),
        ``oof_decision`` and ``oof_tested`` (the chosen C's out-of-fold decisions on the
        given events and which were tested; arrays, not JSON).
    """
    c_values = tuple(float(C) for C in c_values)
    if not c_values:
        raise ConfigError("The logistic readout needs at least one C to try.")
    mean = H.mean(axis=0)
    scale = H.std(axis=0)
    scale[scale == 0] = 1.0
    Z = (H - mean) / scale
    splits = [(tr, te) for tr, te in inner_splits(y, groups, inner_folds, random_state)[0]
              if np.unique(y[tr]).size == 2]
    scores = []
    oof = np.zeros((len(c_values), y.size))
    tested = np.zeros(y.size, dtype=bool)
    for c, C in enumerate(c_values):
        fold = []
        for tr, te in splits:
            oof[c, te] = _fit_logistic(Z[tr], y[tr], C).decision_function(Z[te])
            tested[te] = True
            fold.append(f1_score(y[te], (oof[c, te] > 0).astype(int), average="macro",
                                 labels=[0, 1], zero_division=0))
        scores.append(float(np.mean(fold)) if fold else 0.0)
    best = int(np.argmax(scores))  # ties: the first, i.e. the strongest regularisation
    model = _fit_logistic(Z, y, c_values[best])
    # The same arrays prefix-lr stores (and its arithmetic, bit for bit), so a model file
    # holds this readout as it holds prefix-lr's.
    state = LogisticState(mean=mean, scale=scale, coef=model.coef_[0].reshape(1, -1).copy(),
                          intercept=float(model.intercept_[0]))
    return state, {"C": c_values[best], "macro_f1_cv": scores[best], "scores_cv": scores,
                   "oof_decision": oof[best], "oof_tested": tested}


def fit_readout(H: np.ndarray, y: np.ndarray, groups: np.ndarray | None, readout: str, *,
                grid: Any = "small", inner_folds: int = 5, random_state: int = 0,
                search: str = "exhaustive",
                start: tuple[float, float] | None = None,
                neighbourhood: int = DEFAULT_NEIGHBOURHOOD) -> tuple[Any, dict[str, Any]]:
    """Fit one readout on descriptors H; the record holds its inner-CV choice and score.

    ``score_cv`` is the inner-CV macro-F1 of the readouts scored by it ("svm-macro",
    "lr") and the inner-CV F1(give) of the paper's "svm"; ``oof_decision`` and
    ``oof_tested`` are the chosen setting's out-of-fold decision values on the given
    events (arrays, not JSON). `search`, `start` and `neighbourhood` are the SVM readouts'
    grid search (`cttm.models.svm.fit_rbf_svm`; their record says which ran and how many
    grid points it scored); the logistic readout ignores them.
    """
    if readout in ("svm", "svm-macro"):
        scoring = "f1_give" if readout == "svm" else "macro_f1"
        state, record = fit_rbf_svm(H, y, groups, grid=grid, inner_folds=inner_folds,
                                    random_state=random_state, scoring=scoring,
                                    search=search, start=start, neighbourhood=neighbourhood)
        keep = {k: record[k] for k in ("C", "gamma", f"{scoring}_cv", "search",
                                       "neighbourhood", "points_scored", "oof_decision",
                                       "oof_tested") if k in record}
        return state, {**keep, "score_cv": record[f"{scoring}_cv"]}
    if readout == "lr":
        state, record = logistic_readout(H, y, groups, inner_folds, random_state)
        record.pop("scores_cv")  # a choice's record keeps the chosen C's score only
        return state, {**record, "score_cv": record["macro_f1_cv"]}
    raise ConfigError(f"Unknown readout {readout!r}; known: {', '.join(READOUTS)}.")


def readout_labels_proba(state: Any, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Labels from the readout's own rule (the SVM's sign) and (P(keep), P(give))."""
    return labels_proba_from_decision(state, state.decision_function(H))


def labels_proba_from_decision(state: Any, decision: np.ndarray) -> tuple[np.ndarray,
                                                                          np.ndarray]:
    """(labels, proba) of decision values: the sign, and the SVM's Platt sigmoid or the
    logistic regression's own sigmoid."""
    decision = np.asarray(decision, dtype=np.float64)
    if isinstance(state, RBFSVMState):
        return (decision > 0).astype(np.int64), state.proba_from_decision(decision)
    give = 1.0 / (1.0 + np.exp(-np.clip(decision, -500, 500)))
    return (decision > 0).astype(np.int64), np.column_stack([1.0 - give, give])


def choose_readout(
    views: dict[str, np.ndarray],
    labels: np.ndarray,
    groups: np.ndarray | None,
    *,
    ms: Sequence[int],
    readouts: Sequence[str],
    n_bank: int,
    grid: Any = "small",
    inner_folds: int = 5,
    random_state: int = 0,
    search: str = "exhaustive",
    starts: dict[tuple[str, int, str], tuple[float, float]] | None = None,
    neighbourhood: int = DEFAULT_NEIGHBOURHOOD,
) -> tuple[dict[str, Any], Any]:
    """The best (descriptor, m, readout) by inner-CV score, refitted on all given events.

    Parameters
    ----------
    views : dict kind → ndarray of shape (n, n_bank · D_kind)
        Descriptors of the training events at one τ.
    ms : candidates for m (≤ n_bank); the first m networks' blocks are used.
    search : {'exhaustive', 'halving', 'path'}
        The SVM candidates' grid search (`cttm.models.svm.fit_rbf_svm`).
    starts : dict (descriptor, m, readout) → (C, γ), optional
        Where each SVM candidate's 'path' search starts (that candidate's choice at the
        previous τ); a candidate without an entry searches its whole grid. Only the
        'path' search reads them.
    neighbourhood : {8, 4}
        The 'path' climb's neighbourhood (`cttm.models.svm.fit_rbf_svm`).

    Candidates are tried descriptor by descriptor, m ascending, readouts in the given
    order; a later candidate must score strictly higher to win, so ties go to the
    first (simpler) one.

    Returns
    -------
    choice : dict
        descriptor, m, readout, the inner-CV record, the SVM candidates' ``search`` (for
        'path' with its ``neighbourhood``) and every candidate tried (an SVM candidate with
        its C, γ, ``start`` and ``points_scored``).
    state : the refitted readout
    oof : (decision values (n,), tested (n,) bool)
        The chosen candidate's out-of-fold decisions on the given events.
    """
    fits = []
    for kind, V in views.items():
        D = V.shape[1] // n_bank
        for m in ms:
            for readout in readouts:
                start = None if starts is None or search != "path" else \
                    starts.get((kind, int(m), readout))
                state, record = fit_readout(V[:, : m * D], labels, groups, readout, grid=grid,
                                            inner_folds=inner_folds, random_state=random_state,
                                            search=search, start=start,
                                            neighbourhood=neighbourhood)
                fits.append(((kind, int(m), readout), state, record, start))
    return pick_readout(fits, search, neighbourhood)


def pick_readout(fits: Sequence[tuple[tuple[str, int, str], Any, dict[str, Any], Any]],
                 search: str, neighbourhood: int = DEFAULT_NEIGHBOURHOOD,
                 ) -> tuple[dict[str, Any], Any, tuple[np.ndarray, np.ndarray]]:
    """`choose_readout`'s choice among fitted candidates, in the order they are given.

    `fits` holds ((descriptor, m, readout), refitted state, `fit_readout` record, the
    'path' start it searched from) per candidate; a later candidate must score strictly
    higher to win. Returns (choice, state, (oof decisions, tested)) as `choose_readout`.
    """
    best: tuple[dict[str, Any], Any, Any] | None = None
    tried = []
    for (kind, m, readout), state, record, start in fits:
        record = dict(record)
        entry = {"descriptor": kind, "m": int(m), "readout": readout,
                 "score_cv": record["score_cv"]}
        if readout in ("svm", "svm-macro"):
            entry.update(C=record["C"], gamma=record["gamma"],
                         start=None if start is None else [float(v) for v in start],
                         points_scored=record["points_scored"])
        tried.append(entry)
        if best is None or record["score_cv"] > best[0]["score_cv"]:
            arrays = (record.pop("oof_decision"), record.pop("oof_tested"))
            best = ({"descriptor": kind, "m": int(m), "readout": readout, **record},
                    state, arrays)
    if best is None:
        raise ConfigError("No readout candidate to choose from.")
    climb = {"neighbourhood": int(neighbourhood)} if search == "path" else {}
    return {**best[0], "search": search, **climb, "tried": tried}, best[1], best[2]


def _fit_candidate(views: list[np.ndarray], taus: list[float], *, kind: str, m: int,
                   readout: str, n_bank: int, labels: np.ndarray, groups: np.ndarray | None,
                   grid: Any, inner_folds: int, random_state: int, search: str,
                   neighbourhood: int = DEFAULT_NEIGHBOURHOOD,
                   progress: Any = None) -> list[tuple[Any, dict[str, Any], Any]]:
    """One readout candidate (descriptor `kind`, its first `m` networks, `readout`) fitted
    at each τ in the given order (`views`: that descriptor at each τ, all n_bank networks).

    With the 'path' search an SVM candidate starts at each τ from its own (C, γ) at the
    previous τ, as `choose_readout` is given it; other searches and the logistic readout
    have no start. Per τ: (state, record, start).
    """
    out = []
    start: tuple[float, float] | None = None
    for k, V in enumerate(views):
        D = V.shape[1] // n_bank
        used = start if search == "path" else None
        state, record = fit_readout(V[:, : m * D], labels, groups, readout, grid=grid,
                                    inner_folds=inner_folds, random_state=random_state,
                                    search=search, start=used, neighbourhood=neighbourhood)
        if readout in ("svm", "svm-macro"):
            start = (float(record["C"]), float(record["gamma"]))
        out.append((state, record, used))
        if progress is not None:
            progress(k + 1, len(taus))
    return out


# -- the estimator -----------------------------------------------------------------------
def _as_tuple(value: Any, name: str, allowed: Sequence[Any] | None = None) -> tuple[Any, ...]:
    items = tuple(value) if isinstance(value, list | tuple) else (value,)
    if not items:
        raise ConfigError(f"The '{name}' parameter needs at least one candidate.")
    if allowed is not None:
        bad = [v for v in items if v not in allowed]
        if bad:
            raise ConfigError(f"The '{name}' parameter has unknown value(s) {bad}; known: "
                              f"{', '.join(map(str, allowed))}.")
    return items


class CTTMPlusClassifier(EarlyPredictionMixin, ClassifierMixin, BaseEstimator):
    """CTTM+ : prefix-aware χ² selection, spiking descriptors, readout chosen by inner CV.

    Parameters
    ----------
    config : CTTMConfig, optional
        Stage settings (the paper's by default: V = 40, 250 neurons, STDP, B = 50, …).
    taus : sequence of float
        Observation fractions τ with their own readout.
    selection : {'prefixes', 'events', 'per-tau'}
        χ² over the τ-prefixes of the training events pooled over `taus` (default), over
        whole events (paper), or over each τ's prefixes (one front end per τ).
    n_features : int or sequence of int
        m (default 10, as the paper), or candidates for m chosen per τ by inner CV (the
        bank holds max(m) networks; a smaller m uses the first networks).
    descriptor : str or sequence of str
        One of, or candidates among, 'nhnf' (paper), 'nhnf-no-tail', 'windowed', 'input'.
    readout : str or sequence of str
        One of, or candidates among, 'svm' (paper: RBF SVM scored by F1(give)),
        'svm-macro' (the same scored by macro-F1), 'lr' (balanced logistic regression).
    n_windows : int
        W for the 'windowed' descriptor.
    sample_period_ms : int, optional
        Input clock (ms per sample; paper 5). Presentations lengthen to fit.
    grid : SVM grid (see `cttm.models.svm.grid_values`).
    search : {'exhaustive', 'halving', 'path'}
        How the SVM candidates search the grid (`cttm.models.svm.fit_rbf_svm`); default
        'path' (`cttm.models.svm.PLUS_SEARCH`: on CTTM+'s descriptors it lands where the
        exhaustive search lands on the real datasets and the simulator, with fewer fits;
        see there). With 'path' the τ are fitted longest first: the
        longest τ searches the whole grid, and at each shorter τ every SVM candidate
        (descriptor, m, readout) climbs from that same candidate's (C, γ) at the previous τ.
        Each τ's choice records the search. 'exhaustive' is the search of model files
        written before this option.
    neighbourhood : {8, 4}
        The grid neighbours the 'path' search's climb scores around its current point:
        8 (default, with the diagonals) or 4 (sharing its C or its γ). Ignored by the
        other searches.
    channel_names : sequence of str, optional
    sample_rate_hz : float, optional
        Rate of the training data, recorded as `sample_rate_hz_` (checked by
        `column_order`).
    random_state : int or None
        Seed of every random choice; default None draws a fresh seed, as in scikit-learn.
    n_jobs : int
        Threads for STDP and response simulation.

    Every candidate is scored on the same grouped inner folds of the training subjects
    (macro-F1; the paper's 'svm' is scored by its own F1(give)); per τ the best is refitted
    on all training events. Nothing is chosen on held-out events (docs/ablation.md).
    """

    _parameter_constraints: ClassVar[dict[str, Constraint]] = constraints(
        "config", "taus", "grid", "search", "neighbourhood", "channel_names",
        "sample_rate_hz", "random_state", "n_jobs",
        selection=con.choice(*SELECTIONS), n_features=one_or_more(int_in(1, 10_000)),
        descriptor=one_or_more(con.choice(*DESCRIPTORS)),
        readout=one_or_more(con.choice(*READOUTS)),
        n_windows=int_in(1, 1_000), sample_period_ms=int_in(1, 1_000, none=True))

    def __init__(
        self,
        config: CTTMConfig | None = None,
        *,
        taus: Sequence[float] = PAPER_TAUS,
        selection: str = "prefixes",
        n_features: Any = 10,
        descriptor: Any = ("nhnf", "windowed"),
        readout: Any = ("svm-macro", "lr"),
        n_windows: int = 4,
        sample_period_ms: int | None = None,
        grid: Any = "small",
        search: str = PLUS_SEARCH,
        neighbourhood: int = DEFAULT_NEIGHBOURHOOD,
        channel_names: Sequence[str] | None = None,
        sample_rate_hz: float | None = None,
        random_state: int | None = None,
        n_jobs: int = 1,
    ) -> None:
        self.config = config
        self.taus = taus
        self.selection = selection
        self.n_features = n_features
        self.descriptor = descriptor
        self.readout = readout
        self.n_windows = n_windows
        self.sample_period_ms = sample_period_ms
        self.grid = grid
        self.search = search
        self.neighbourhood = neighbourhood
        self.channel_names = channel_names
        self.sample_rate_hz = sample_rate_hz
        self.random_state = random_state
        self.n_jobs = n_jobs

    _fitted_attributes = _FITTED

    def _config(self) -> CTTMConfig:
        cfg = resolve_config(self.config)
        if self.sample_period_ms is not None:
            period = int(self.sample_period_ms)
            if period < cfg.quantize.neurons_per_level:
                raise ConfigError(
                    f"The 'sample_period_ms' parameter must be >= neurons_per_level "
                    f"({cfg.quantize.neurons_per_level}). Got {self.sample_period_ms!r}.")
            cfg = dataclasses.replace(
                cfg, quantize=dataclasses.replace(cfg.quantize, sample_period_ms=period))
        return cfg

    def _candidates(self) -> tuple[tuple[int, ...], tuple[str, ...], tuple[str, ...]]:
        if self.search not in SEARCHES:
            raise ConfigError(f"The 'search' parameter must be one of {', '.join(SEARCHES)}. "
                              f"Got {self.search!r}.")
        check_neighbourhood(self.neighbourhood)
        ms = _as_tuple(self.n_features, "n_features")
        if any(isinstance(m, bool) or not isinstance(m, int | np.integer) or m < 1 for m in ms):
            raise ConfigError(f"The 'n_features' parameter must hold ints >= 1. Got {ms!r}.")
        return (tuple(sorted(int(m) for m in ms)),
                _as_tuple(self.descriptor, "descriptor", DESCRIPTORS),
                _as_tuple(self.readout, "readout", READOUTS))

    def fit(self, X: Sequence[Any], y: Any, groups: Any = None) -> CTTMPlusClassifier:
        """Fit front end(s), descriptors and the per-τ readout chosen by inner CV.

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
        """Fit the front end(s) and simulate the training descriptors; return the readout
        candidates' fits, one piece per (candidate, τ), except that an SVM candidate's τ
        follow each other with the 'path' search (one piece for all its τ). `finish_fit`
        with their results makes each τ's choice and completes the fit; `fit` is exactly
        that (see `EarlyPredictionMixin.start_fit`). Parameters as in `fit`.
        """
        self._check_parameters()
        cfg = self._config()
        events = check_events(X)
        labels = check_labels(y, len(events))
        if np.unique(labels).size < 2:
            raise DataError("CTTM+ needs training events of both classes (give and keep).")
        groups_arr = None if groups is None else np.asarray(groups)
        if groups_arr is not None and groups_arr.shape != (len(events),):
            raise DataError(f"groups must have one entry per event ({len(events)}).")
        selection = self.selection
        if selection not in SELECTIONS:
            raise ConfigError(f"The 'selection' parameter must be one of {', '.join(SELECTIONS)}."
                              f" Got {selection!r}.")
        taus = check_taus(self.taus)
        ms, kinds, readouts = self._candidates()
        n_windows = int(self.n_windows)
        if n_windows < 1:
            raise ConfigError(f"The 'n_windows' parameter must be >= 1. Got {self.n_windows!r}.")
        names = None if self.channel_names is None else list(self.channel_names)
        seed = resolve_seed(self.random_state)
        self._forget_fit()
        self._report("features + STDP", 0, 1)

        def front(selection_taus: np.ndarray | None) -> SpikingFrontEnd:
            return fit_front_end(events, labels, cfg, n_features=ms[-1],
                                 selection_taus=selection_taus, channel_names=names,
                                 random_state=seed, n_jobs=self.n_jobs)

        if selection == "per-tau":
            fronts = [front(np.array([t])) for t in taus]
        else:
            fronts = [front(None if selection == "events" else taus)]
        self._report("features + STDP", 1, 1)
        views = self._views(fronts, events, taus, kinds, n_windows)
        order = search_order(taus, self.search)
        # One piece per (candidate, τ), except that with the 'path' search an SVM candidate
        # walks τ from the longest prefix down, each τ starting from its own (C, γ) at the
        # previous one: one piece for all its τ, in that order.
        candidates = [(kind, int(m), readout) for kind in kinds for m in ms
                      for readout in readouts]
        plan = []
        for c, (_, _, readout) in enumerate(candidates):
            if self.search == "path" and readout in ("svm", "svm-macro"):
                plan.append((c, order))
            else:
                plan.extend((c, [t]) for t in order)
        common = {"n_bank": ms[-1], "labels": labels, "groups": groups_arr, "grid": self.grid,
                  "inner_folds": cfg.evaluation.inner_folds, "random_state": seed,
                  "search": self.search, "neighbourhood": int(self.neighbourhood)}
        self._hold_fit(len(plan), (fronts, taus, n_windows, candidates, plan, len(events)))
        self._record_input(events, names, self.sample_rate_hz)
        pieces = []
        for c, ts in plan:
            kind, m, readout = candidates[c]
            pieces.append(FitPiece(
                _fit_candidate, ([views[kind][t] for t in ts], [float(taus[t]) for t in ts]),
                {"kind": kind, "m": m, "readout": readout, **common},
                label=f"{kind}, m = {m}, {readout} at " + ", ".join(f"τ = {taus[t]:g}"
                                                                    for t in ts),
                steps=len(ts)))
        return pieces

    def finish_fit(self, results: Sequence[Any]) -> CTTMPlusClassifier:
        """Store the per-τ readouts that `start_fit`'s pieces chose (results in piece order)."""
        fronts, taus, n_windows, candidates, plan, n_events = self._resume_fit(results)
        fitted: dict[tuple[int, int], Any] = {}
        for (c, ts), result in zip(plan, results, strict=True):
            fitted.update(((c, t), r) for t, r in zip(ts, result, strict=True))
        n_tau = taus.size
        choices: list[Any] = [None] * n_tau
        readout_states: list[Any] = [None] * n_tau
        inner_labels: list[Any] = [None] * n_tau
        inner_proba: list[Any] = [None] * n_tau
        inner_tested = np.ones(n_events, dtype=bool)
        for t in range(n_tau):
            choice, state, (oof, tested) = pick_readout(
                [(candidates[c], *fitted[c, t]) for c in range(len(candidates))],
                self.search, int(self.neighbourhood))
            choices[t] = {"tau": float(taus[t]), **choice}
            readout_states[t] = state
            inner_labels[t], inner_proba[t] = labels_proba_from_decision(state, oof)
            inner_tested &= tested
        self.fronts_ = fronts
        self.choices_ = choices
        self.readouts_ = readout_states
        self.taus_ = taus
        self.n_windows_ = n_windows
        # The chosen readouts' out-of-fold predictions: this model's own inner validation.
        self._store_inner_predictions(taus, np.array(inner_labels), np.array(inner_proba),
                                      inner_tested)
        return self

    def _views(self, fronts: list[SpikingFrontEnd], events: list[np.ndarray], taus: np.ndarray,
               kinds: Sequence[str], n_windows: int) -> dict[str, np.ndarray]:
        if len(fronts) == 1:
            return descriptor_views(fronts[0], events, taus, kinds, n_windows=n_windows,
                                    n_jobs=self.n_jobs,
                                    progress=lambda d, t: self._report("responses", d, t))
        parts = [descriptor_views(f, events, np.array([tau]), kinds, n_windows=n_windows,
                                  n_jobs=self.n_jobs) for f, tau in zip(fronts, taus,
                                                                       strict=True)]
        return {k: np.concatenate([p[k] for p in parts], axis=0) for k in kinds}

    # -- prediction ----------------------------------------------------------------------
    def _fitted_taus(self) -> np.ndarray | None:
        check_fitted(self, _FITTED)
        return self.taus_

    def _positions(self, taus: np.ndarray) -> list[int]:
        """Readout index of each τ, already resolved against the fitted τ."""
        return [int(np.flatnonzero(self.taus_ == tau)[0]) for tau in taus]

    def _predict_positions(self, events: list[np.ndarray], taus: np.ndarray,
                           positions: list[int], cut: bool) -> tuple[np.ndarray, np.ndarray]:
        """Labels (n_τ, n) and proba (n_τ, n, 2); `cut`: cut each τ-prefix from full events."""
        kinds = sorted({self.choices_[p]["descriptor"] for p in positions})
        labels = np.zeros((len(positions), len(events)), dtype=np.int64)
        proba = np.zeros((len(positions), len(events), 2))
        by_front: dict[int, list[int]] = {}
        for j, p in enumerate(positions):
            by_front.setdefault(p if len(self.fronts_) > 1 else 0, []).append(j)
        for f, rows in by_front.items():
            cut_taus = taus[rows] if cut else np.array([1.0])
            views = descriptor_views(self.fronts_[f], events, cut_taus, kinds,
                                     n_windows=self.n_windows_, n_jobs=self.n_jobs)
            for r, j in enumerate(rows):
                choice = self.choices_[positions[j]]
                H = views[choice["descriptor"]][r if cut else 0]
                D = H.shape[1] // self.fronts_[f].n_features
                labels[j], proba[j] = readout_labels_proba(
                    self.readouts_[positions[j]], H[:, : choice["m"] * D])
        return labels, proba

    def predict_with_proba_taus(self, X: Sequence[Any], taus: Sequence[float]) -> tuple[
            np.ndarray, np.ndarray]:
        """Labels (n_taus, n_events) and P(keep), P(give) (n_taus, n_events, 2) of every
        event's τ-prefix.

        The contract's method (`EarlyPredictionMixin`), overridden only to simulate all τ
        of an event in one pass sharing the common prefix; each prefix is still cut and
        encoded from its own samples, so the result equals `_predict_tau` on the cut
        prefixes.
        """
        events = self._checked_events(X)
        taus_arr = self._checked_taus(taus)
        labels, proba = self._predict_positions(events, taus_arr, self._positions(taus_arr),
                                                True)
        return labels, finite_probabilities(proba, self, taus_arr)

    def _predict_tau(self, X: list[np.ndarray], tau: float) -> tuple[np.ndarray, np.ndarray]:
        """(labels, proba) of already-cut, validated prefixes with the readout of τ."""
        labels, proba = self._predict_positions(
            X, np.array([tau]), self._positions(np.array([tau])), False)
        return labels[0], proba[0]

    def start_prefix(self) -> CTTMPlusPrefixState:
        """An empty event prefix to extend sample by sample (`CTTMPlusPrefixState`): the
        streaming predictor's exact incremental path."""
        check_fitted(self, _FITTED)
        return CTTMPlusPrefixState(self)

    def fold_info(self) -> dict[str, Any]:
        """Per τ: the selected encodings and the inner-CV choice (descriptor, m, readout)."""
        check_fitted(self, _FITTED)
        return {
            "selected_features": [list(f.extractor.selected_names_) for f in self.fronts_],
            "choices": [{k: v for k, v in c.items() if k != "tried"} for c in self.choices_],
        }

    def front_end(self, tau: float = 1.0) -> SpikingFrontEnd:
        """The fitted front end that encodes prefixes at `tau` (the one front end unless
        ``selection="per-tau"``, which fits one per τ: then `tau` must be a fitted τ)."""
        check_fitted(self, _FITTED)
        if len(self.fronts_) == 1:
            return self.fronts_[0]
        return self.fronts_[self._positions(np.array([self._resolve_tau(tau)]))[0]]

    # -- stored state (model files: cttm.models.persist) -------------------------------
    def model_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """(meta, arrays): the front end(s), each τ's readout and the choices made."""
        from cttm.models._state import input_meta, prefixed

        check_fitted(self, _FITTED)
        arrays = {"taus": np.asarray(self.taus_, dtype=np.float64)}
        for f, front in enumerate(self.fronts_):
            arrays.update(prefixed(f"front{f}/", front.to_arrays()))
        for t, state in enumerate(self.readouts_):
            arrays.update(prefixed(f"readout{t}/", state.to_arrays()))
        meta = {"n_fronts": len(self.fronts_), "n_windows": int(self.n_windows_),
                "choices": self.choices_, **input_meta(self)}
        return meta, arrays

    @classmethod
    def from_model_state(cls, params: dict[str, Any], meta: dict[str, Any],
                         arrays: dict[str, np.ndarray]) -> CTTMPlusClassifier:
        """A fitted model from `model_state` output and its parameters (DataError if the
        pieces disagree, ConfigError if a parameter is invalid).

        Each τ's choice must be one of the parameters' candidates, and its readout must
        take the descriptor that choice names with its m networks.
        """
        from cttm.models._state import meta_value, restore_inputs, stored_taus, sub_arrays

        model = cls(**params)
        cfg = model._config()
        ms, kinds, readouts = model._candidates()
        if model.selection not in SELECTIONS:
            raise ConfigError(f"The 'selection' parameter must be one of "
                              f"{', '.join(SELECTIONS)}. Got {model.selection!r}.")
        taus = stored_taus(arrays, check_taus(model.taus))
        n_windows = meta_value(meta, "n_windows", int)
        if n_windows != model.n_windows:
            raise DataError(f"The stored descriptors use {n_windows} windows; the "
                            f"'n_windows' parameter says {model.n_windows!r}.")
        n_fronts = taus.size if model.selection == "per-tau" else 1
        if meta_value(meta, "n_fronts", int) != n_fronts:
            raise DataError(f"The stored model has {meta['n_fronts']} front end(s); selection "
                            f"{model.selection!r} over {taus.size} τ needs {n_fronts}.")
        names = None if model.channel_names is None else list(model.channel_names)
        fronts = [SpikingFrontEnd.from_arrays(sub_arrays(arrays, f"front{f}/"),
                                              front_config(cfg, ms[-1]), names)
                  for f in range(n_fronts)]
        if len({f.extractor.n_channels_in_ for f in fronts}) != 1:
            raise DataError("The stored front ends were fitted on different channel counts.")
        choices = meta_value(meta, "choices", list)
        if len(choices) != taus.size:
            raise DataError(f"The stored model has {len(choices)} readout choices for "
                            f"{taus.size} τ.")
        states: list[Any] = []
        B = cfg.descriptor.n_bins
        for t, choice in enumerate(choices):
            where = f"τ = {taus[t]:g}"
            if not isinstance(choice, dict):
                raise DataError(f"The stored readout choice at {where} is not an object.")
            tau = meta_value(choice, "tau", float)
            kind = meta_value(choice, "descriptor", str)
            m = meta_value(choice, "m", int)
            readout = meta_value(choice, "readout", str)
            if tau != taus[t] or kind not in kinds or m not in ms or readout not in readouts:
                raise DataError(
                    f"The stored readout choice at {where} (τ {tau!r}, descriptor {kind!r}, "
                    f"m {m!r}, readout {readout!r}) is not among the candidates of the "
                    f"parameters (descriptor {list(kinds)}, m {list(ms)}, readout "
                    f"{list(readouts)}).")
            kind_of = RBFSVMState if readout in ("svm", "svm-macro") else LogisticState
            state = kind_of.from_arrays(sub_arrays(arrays, f"readout{t}/"))
            width = m * descriptor_width(kind, B, n_windows)
            if state.mean.shape[0] != width:
                raise DataError(f"The stored readout at {where} takes "
                                f"{state.mean.shape[0]} columns; its choice ({kind}, m = {m}) "
                                f"gives {width}.")
            states.append(state)
        restore_inputs(model, meta, fronts[0].extractor.n_channels_in_)
        model.fronts_ = fronts
        model.choices_ = choices
        model.readouts_ = states
        model.taus_ = taus
        model.n_windows_ = n_windows
        return model


class CTTMPlusPrefixState:
    """A growing event prefix of a fitted CTTM+, extended one sample at a time.

    `extend` appends a sample; `predict_proba(τ)` gives P(keep), P(give) of the prefix held
    with τ's readout, equal bit for bit to ``model.predict_proba([prefix], tau=τ)[0]`` (the
    tests check it). Each front end keeps its networks' responses in a `SpikingPrefix`
    (the state after the final samples, a copy run through the rest and the silent tail),
    brought up to the samples held when a τ that reads it is predicted; the descriptor of
    τ's choice (NHNF, windowed, without the tail, or of the input) is computed from those
    responses by the same `response_views` / `input_view` as offline. Spike times are kept
    only by front ends whose readouts need them (windowed, no-tail).

    Parameters
    ----------
    model : CTTMPlusClassifier
        Fitted.

    Attributes
    ----------
    n_samples : int
    lookahead : int
        Samples after a sample before its levels are final.
    n_restarts : int
        Times a level the networks took changed, over the front ends (0 with this
        package's front end).
    """

    def __init__(self, model: CTTMPlusClassifier) -> None:
        check_fitted(model, _FITTED)
        self.model = model
        self.lookahead = prefix_lookahead(model._config())
        timed = ("windowed", "nhnf-no-tail")
        needs_spikes = [False] * len(model.fronts_)
        for p, choice in enumerate(model.choices_):
            if choice["descriptor"] in timed:
                needs_spikes[self._front_of(p)] = True
        self._fronts = [SpikingPrefix(f.extractor, f.quantizer, f.bank, self.lookahead,
                                      record_spikes=needs_spikes[k])
                        for k, f in enumerate(model.fronts_)]
        self._samples: list[np.ndarray] = []

    def _front_of(self, position: int) -> int:
        return position if len(self.model.fronts_) > 1 else 0

    @property
    def n_samples(self) -> int:
        return len(self._samples)

    @property
    def n_restarts(self) -> int:
        return sum(f.n_restarts for f in self._fronts)

    def clear(self) -> None:
        """Forget every sample: an empty prefix again (the memory is kept)."""
        self._samples = []
        for f in self._fronts:
            f.clear()

    def extend(self, sample: Any) -> None:
        """Append one sample of shape (M,), in the model's channel order."""
        self._samples.append(checked_sample(sample, self.model.n_channels_in_))

    def predict_proba(self, tau: float | None = None) -> np.ndarray:
        """P(keep), P(give) of the prefix held at τ's readout, shape (2,)."""
        if not self._samples:
            raise DataError("The prefix is empty: extend it by a sample first.")
        model = self.model
        t = model._resolve_tau(tau)
        p = model._positions(np.array([t]))[0]
        spiking = self._fronts[self._front_of(p)]
        if spiking.n_samples != len(self._samples):
            spiking.update(np.vstack(self._samples))
        choice = model.choices_[p]
        kind = choice["descriptor"]
        bank = spiking.bank
        parts = []
        for i, branch in enumerate(spiking.branches[:choice["m"]]):
            if kind == "input":
                parts.append(input_view([spiking.levels[:, i]], bank, i))
                continue
            spikes = branch.spikes if branch.spikes is not None else np.zeros(
                (0, 2), dtype=np.int64)
            rows = np.column_stack([np.zeros(spikes.shape[0], dtype=np.int64), spikes])
            parts.append(response_views(
                (kind,), rows, branch.counts[None, :], np.array([spiking.duration_ms]),
                branch.network.n_neurons, bank.descriptor.n_bins, bank.descriptor.tail_ms,
                model.n_windows_)[kind])
        _, proba = readout_labels_proba(model.readouts_[p], np.hstack(parts))
        return finite_probabilities(proba, model)[0]
