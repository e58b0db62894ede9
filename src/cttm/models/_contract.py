"""The early-prediction contract every estimator meets (docs/architecture.md).

One answer to "what does method m say about event k at τ?":
``predict_with_proba_taus(X_full, taus) -> (labels (n_τ, n), proba (n_τ, n, 2))``. It is
written once, here: validate X against what the model was fitted on, cut each τ-prefix
with the one prefix rule (`cttm._prefix`), and call the method's own per-τ hook
``_predict_tau(X_prefix, tau)`` once per τ. A method implements only that hook (CTTM also
overrides `predict_with_proba_taus` to reuse each event's shared prefix in one simulation);
`predict` and `predict_proba` are thin wrappers over the same hook, so the evaluation
runner, the command line, model files and the streaming predictor all get the same labels
and probabilities for the same prefix.

Labels always come from the method's own decision rule (an SVM's sign, a nearest-template
vote), never from an argmax of probabilities that a calibration step may have shifted.

The mixin also records what the model was fitted on — channel names, channel count,
sample rate — and `column_order` maps data with named channels onto the model's columns,
so reordered channels are used by name and a missing channel or another rate is refused
before anything runs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cttm._prefix import truncate_events
from cttm._types import FloatArray
from cttm._validation import check_events, check_fitted, check_fraction, check_taus
from cttm.exceptions import ConfigError, DataError, ModelOutputError
from cttm.models._constraints import check_parameters

__all__ = ["EarlyPredictionMixin", "EncodedPrefixMixin", "FitPiece", "check_random_state",
           "finite_probabilities", "resolve_seed"]

_FIT_HINT = "Pass the same raw channels, in the same order, as in fit."
# Grouped folds of the inner validation of methods without an inner CV of their own.
INNER_FOLDS = 3
_RATE_TOLERANCE = 1e-6


def resolve_seed(random_state: Any) -> int:
    """The one `random_state` rule of every estimator (scikit-learn's).

    An int is a fixed seed (same seed, same model); None draws a fresh seed from the
    operating system's entropy, so two fits differ. Anything else is a ConfigError.

    >>> resolve_seed(7)
    7
    >>> isinstance(resolve_seed(None), int)
    True
    """
    if random_state is None:
        return int(np.random.SeedSequence().generate_state(1, dtype=np.uint32)[0])
    if isinstance(random_state, bool) or not isinstance(random_state, int | np.integer):
        raise ConfigError(
            f"The 'random_state' parameter must be an int or None. Got {random_state!r}.")
    if random_state < 0:
        raise ConfigError(
            f"The 'random_state' parameter must be a non-negative int or None. Got "
            f"{random_state!r}.")
    return int(random_state)


def check_random_state(random_state: Any) -> np.random.Generator:
    """A NumPy Generator from `random_state` under the rule of `resolve_seed`."""
    return np.random.default_rng(resolve_seed(random_state))


def check_sample_rate(value: Any, name: str = "sample_rate_hz") -> float | None:
    """A positive, finite sample rate in Hz, or None when not given."""
    if value is None:
        return None
    try:
        rate = float(value)
    except (TypeError, ValueError):
        rate = float("nan")
    if isinstance(value, bool) or not np.isfinite(rate) or rate <= 0:
        raise ConfigError(f"The '{name}' parameter must be a positive number of Hz. "
                          f"Got {value!r}.")
    return rate


def finite_probabilities(proba: Any, estimator: Any, taus: Any = None) -> FloatArray:
    """`proba` as float64 when every probability is finite, else one ModelOutputError.

    A label is never given for a NaN probability: a model whose fitted state overflows
    (e.g. a forged scale of 1e-300) must fail loudly rather than report "keep".
    `proba` is (n, 2), or (n_τ, n, 2) with `taus` naming each row.
    """
    out = np.asarray(proba, dtype=np.float64)
    if np.isfinite(out).all():
        return out
    where = tuple(int(i) for i in np.argwhere(~np.isfinite(out))[0])
    at = ""
    if out.ndim == 3:
        at = f" at τ = {float(np.asarray(taus)[where[0]]):g}" if taus is not None else ""
        where = where[1:]
    raise ModelOutputError(
        f"This {type(estimator).__name__} gave a non-finite probability ({out[where]!r}) "
        f"for event {where[0]}{at}: its fitted state cannot give probabilities (values "
        "that overflow, e.g. a forged scale or coefficient), so it gives no labels.")


@dataclass(frozen=True, eq=False)
class FitPiece:
    """One part of a fit that needs nothing from the other parts: ``function(*args, **kwargs)``.

    `EarlyPredictionMixin.start_fit` returns these (e.g. one per τ readout); anyone may run
    them in any order or place (a cluster worker), and `finish_fit` takes their results in
    the order of the pieces. `function` is a module-level function, so that a piece pickles
    by reference; it accepts ``progress=callable(done, total)`` as a keyword. `label` names
    the piece in progress and error messages, `steps` is how many progress steps it makes.
    """

    function: Callable[..., Any]
    args: tuple[Any, ...] = ()
    kwargs: dict[str, Any] = field(default_factory=dict)
    label: str = ""
    steps: int = 1

    def run(self, progress: Callable[[int, int], None] | None = None) -> Any:
        """The piece's result; `progress(done, steps)` after each of its steps, if given.

        An error keeps its type and message, with a note naming the piece.
        """
        try:
            return self.function(*self.args, **self.kwargs, progress=progress)
        except Exception as exc:
            if self.label:
                exc.add_note(f"In the fit piece {self.label}.")
            raise


class EarlyPredictionMixin:
    """`predict_with_proba_taus`, `predict`, `predict_proba` and input bookkeeping.

    A subclass sets ``_fitted_attributes`` (checked before predicting), calls
    `_record_input` at the end of `fit`, and implements `_predict_tau`. A per-τ method
    (one readout per fitted τ) also returns its fitted τ from `_fitted_taus`, so that a τ
    without a readout is refused before anything is computed.

    Attributes set by `_record_input`
    ----------------------------------
    classes_ : ndarray ``[0, 1]`` (keep, give)
    n_channels_in_ : int
        M raw channels seen in fit.
    channel_names_in_ : ndarray of str, shape (M,), or None
        Their names, when the estimator was given ``channel_names``.
    sample_rate_hz_ : float or None
        The rate of the training data, when the estimator was given ``sample_rate_hz``.
    """

    _fitted_attributes: tuple[str, ...] = ("classes_", "n_channels_in_")

    # -- the one per-method hook -------------------------------------------------------
    def _predict_tau(self, X: list[FloatArray], tau: float) -> tuple[np.ndarray, FloatArray]:
        """Labels (n,) int64 and probabilities (n, 2) (keep, give) of observed prefixes.

        `X` is validated and already cut; `tau` names the observed fraction and picks the
        readout trained for it.
        """
        raise NotImplementedError  # pragma: no cover - every estimator defines it

    def _fitted_taus(self) -> np.ndarray | None:
        """The τ with a readout of their own, or None when any τ in (0, 1] is served."""
        return None

    # -- bookkeeping -------------------------------------------------------------------
    def _record_input(self, events: Sequence[FloatArray], channel_names: Any,
                      sample_rate_hz: Any) -> None:
        """Remember the channels and rate of the training data (called at the end of fit)."""
        n_channels = int(events[0].shape[1])
        names = None
        if channel_names is not None:
            names = np.array([str(c) for c in channel_names], dtype=object)
            if names.shape != (n_channels,):
                raise ConfigError(
                    f"The 'channel_names' parameter names {names.size} channels but X has "
                    f"{n_channels}.")
            if len(set(names.tolist())) != names.size:
                dupes = sorted({c for c in names.tolist() if names.tolist().count(c) > 1})
                raise ConfigError(f"The 'channel_names' parameter repeats {dupes}.")
        self.classes_ = np.array([0, 1])
        self.n_channels_in_ = n_channels
        self.channel_names_in_ = names
        self.sample_rate_hz_ = check_sample_rate(sample_rate_hz)

    def _check_parameters(self) -> None:
        """ConfigError unless every parameter meets the class's `_parameter_constraints`
        (`cttm.models._constraints`: the same check a model file's parameters pass)."""
        if getattr(type(self), "_parameter_constraints", None):
            check_parameters(type(self), self.get_params(deep=False))

    # -- a fit in parts --------------------------------------------------------------------
    def start_fit(self, X: Any, y: Any, groups: Any = None) -> list[FitPiece]:
        """Fit everything up to the parts that are independent of each other; return them.

        ``finish_fit([p.run() for p in start_fit(X, y, groups)])`` is ``fit(X, y, groups)``
        exactly, wherever the pieces ran: what a cluster splits finer than one fold (e.g.
        CTTM's per-τ SVM searches after the shared front end). This default fits the whole
        model here and returns no pieces.
        """
        self.fit(X, y, groups=groups)
        return []

    def _fit_in_turn(self, X: Any, y: Any, groups: Any, stage: str) -> Any:
        """`start_fit`, every piece here in order (reported as `stage`), `finish_fit`."""
        pieces = self.start_fit(X, y, groups)
        total = sum(p.steps for p in pieces)
        results, done = [], 0
        for piece in pieces:
            results.append(piece.run(
                progress=lambda d, _t, base=done: self._report(stage, base + d, total)))
            done += piece.steps
        return self.finish_fit(results)

    def _forget_fit(self) -> None:
        """Drop the fitted attributes: a fit in parts is not a model until `finish_fit`."""
        for name in self._fitted_attributes:
            self.__dict__.pop(name, None)

    def _hold_fit(self, n_pieces: int, pending: Any) -> None:
        """Keep what `finish_fit` needs besides the results of the `n_pieces` pieces."""
        self._pending_fit_ = (n_pieces, pending)

    def _resume_fit(self, results: Sequence[Any]) -> Any:
        """What `_hold_fit` kept, once `results` has one entry per piece (ConfigError)."""
        held = getattr(self, "_pending_fit_", None)
        if held is None:
            raise ConfigError("finish_fit needs start_fit first.")
        n_pieces, pending = held
        if len(results) != n_pieces:
            raise ConfigError(f"finish_fit got {len(results)} results for {n_pieces} pieces.")
        del self._pending_fit_
        return pending

    def finish_fit(self, results: Sequence[Any]) -> Any:
        """Complete a fit begun by `start_fit` with its pieces' results, in their order."""
        if len(results):
            raise ConfigError(f"{type(self).__name__}.start_fit returned no pieces; "
                              f"finish_fit got {len(results)} results.")
        return self

    def set_progress_hook(self, hook: Callable[[str, int, int], None] | None) -> None:
        """Report fit stages as hook(stage, done, total); methods without stages ignore it."""
        self._hook = hook

    def _report(self, stage: str, done: int, total: int) -> None:
        hook = getattr(self, "_hook", None)
        if hook is not None:
            hook(stage, done, total)

    def fold_info(self) -> dict[str, Any]:
        """What this fit chose (selected encodings, hyper-parameters), for results.json."""
        return {}

    def _store_inner_predictions(self, taus: np.ndarray, labels: np.ndarray,
                                 proba: np.ndarray, tested: np.ndarray) -> None:
        """Keep the out-of-fold predictions the method's own inner CV made in fit."""
        self.inner_taus_ = np.asarray(taus, dtype=np.float64)
        self.inner_labels_ = np.asarray(labels, dtype=np.int64)
        self.inner_proba_ = np.asarray(proba, dtype=np.float64)
        self.inner_tested_ = np.asarray(tested, dtype=bool)

    def inner_predictions(self, X: Any, y: Any, groups: Any, taus: Sequence[float]) -> tuple[
            np.ndarray, np.ndarray, FloatArray]:
        """Out-of-sample predictions on this model's own training events, for every τ.

        What an outer fold may use to choose anything after fitting (e.g. the early-
        decision threshold) without looking at its held-out subject. Methods with an inner
        cross-validation of their own (the SVM grid search of CTTM and Ishii) return its
        out-of-fold predictions at no cost; template methods predict training events that
        are not templates; any other method is refitted on grouped inner folds
        (`INNER_FOLDS`).

        Parameters
        ----------
        X, y, groups
            The training events, labels and subjects this model was fitted on.
        taus : sequence of float

        Returns
        -------
        index : ndarray of int
            Which training events were predicted.
        labels : ndarray of shape (n_taus, n_index)
        proba : ndarray of shape (n_taus, n_index, 2)
        """
        check_fitted(self, self._fitted_attributes)
        taus_arr = check_taus(taus)
        stored = getattr(self, "inner_proba_", None)
        if stored is not None and stored.shape[1] == len(X):
            pos = [np.flatnonzero(np.abs(self.inner_taus_ - t) <= 1e-9) for t in taus_arr]
            if all(p.size for p in pos):
                rows = np.array([p[0] for p in pos])
                index = np.flatnonzero(self.inner_tested_)
                return (index, self.inner_labels_[rows][:, index],
                        self.inner_proba_[rows][:, index])
        return self._refit_inner_predictions(X, y, groups, taus_arr)

    def _refit_inner_predictions(self, X: Any, y: Any, groups: Any,
                                 taus: np.ndarray) -> tuple[np.ndarray, np.ndarray, FloatArray]:
        from sklearn.base import clone
        from sklearn.model_selection import GroupKFold, StratifiedKFold

        events = check_events(X)
        labels_in = np.asarray(y, dtype=np.int64)
        groups_arr = None if groups is None else np.asarray(groups)
        n_groups = 0 if groups_arr is None else np.unique(groups_arr).size
        if n_groups >= 2:
            splits = GroupKFold(n_splits=min(INNER_FOLDS, n_groups)).split(
                events, labels_in, groups_arr)
        else:
            seed = resolve_seed(getattr(self, "random_state", 0))
            splits = StratifiedKFold(n_splits=INNER_FOLDS, shuffle=True,
                                     random_state=seed).split(events, labels_in)
        out_labels = np.zeros((taus.size, len(events)), dtype=np.int64)
        out_proba = np.zeros((taus.size, len(events), 2))
        tested = np.zeros(len(events), dtype=bool)
        for train, test in splits:
            if np.unique(labels_in[train]).size < 2:
                continue  # an inner fold without both classes cannot be fitted
            inner = clone(self)
            inner.fit([events[i] for i in train], labels_in[train],
                      groups=None if groups_arr is None else groups_arr[train])
            lab, prob = inner.predict_with_proba_taus([events[i] for i in test], taus)
            out_labels[:, test], out_proba[:, test] = lab, prob
            tested[test] = True
        index = np.flatnonzero(tested)
        return index, out_labels[:, index], out_proba[:, index]

    def column_order(self, channel_names: Sequence[str], sample_rate_hz: float | None = None,
                     *, allow_extra: bool = False) -> np.ndarray:
        """Column indices that put data with `channel_names` into the model's channel order.

        Parameters
        ----------
        channel_names : sequence of str
            The data's channel names, in its column order.
        sample_rate_hz : float, optional
            The data's sample rate; checked against the model's when both are known.
        allow_extra : bool, default False
            Accept (and drop) channels the model was not fitted on, e.g. the other channels
            of a live sensor stream. By default an unknown channel is an error.

        Returns
        -------
        ndarray of int, shape (n_channels_in_,)
            ``data[:, order]`` has the model's channels in the model's order.

        Raises
        ------
        DataError
            A channel the model needs is missing, an unknown channel is present (unless
            `allow_extra`), or the rate differs.
        """
        check_fitted(self, self._fitted_attributes)
        names = [str(c) for c in channel_names]
        model_rate = getattr(self, "sample_rate_hz_", None)
        if sample_rate_hz is not None and model_rate is not None:
            rate = check_sample_rate(sample_rate_hz)
            if rate is not None and abs(rate - model_rate) > _RATE_TOLERANCE * model_rate:
                raise DataError(
                    f"The data are sampled at {rate:g} Hz but this {type(self).__name__} was "
                    f"fitted on {model_rate:g} Hz data. Resample the data to {model_rate:g} Hz "
                    "(causally) or train a model at this rate.")
        model_names = self.channel_names_in_
        if model_names is None:
            if len(names) != self.n_channels_in_:
                raise DataError(
                    f"The data have {len(names)} channels but this {type(self).__name__} was "
                    f"fitted on {self.n_channels_in_} unnamed channels. {_FIT_HINT}")
            return np.arange(self.n_channels_in_)
        if len(set(names)) != len(names):
            dupes = sorted({c for c in names if names.count(c) > 1})
            raise DataError(f"The data name channel(s) {dupes} more than once.")
        position = {c: i for i, c in enumerate(names)}
        missing = [c for c in model_names.tolist() if c not in position]
        if missing:
            shown = ", ".join(repr(c) for c in missing[:5])
            more = f" and {len(missing) - 5} more" if len(missing) > 5 else ""
            raise DataError(
                f"The data lack channel(s) {shown}{more} that this {type(self).__name__} was "
                f"fitted on; it needs all of {self.n_channels_in_} channels by name.")
        known = set(model_names.tolist())
        unknown = [c for c in names if c not in known]
        if unknown and not allow_extra:
            shown = ", ".join(repr(c) for c in unknown[:5])
            more = f" and {len(unknown) - 5} more" if len(unknown) > 5 else ""
            raise DataError(
                f"The data have channel(s) {shown}{more} that this {type(self).__name__} was "
                "not fitted on. Drop them, or check that this is the model for these data.")
        return np.array([position[c] for c in model_names.tolist()], dtype=np.int64)

    # -- the contract ------------------------------------------------------------------
    def _checked_events(self, X: Any) -> list[FloatArray]:
        check_fitted(self, self._fitted_attributes)
        return check_events(X, n_channels=self.n_channels_in_, fitted_hint=_FIT_HINT,
                            estimator_name=type(self).__name__)

    def _resolve_tau(self, tau: Any) -> float:
        """τ as a float in (0, 1] with a readout (1.0 when None), or one ConfigError."""
        t = 1.0 if tau is None else check_fraction(tau, "tau")
        fitted = self._fitted_taus()
        if fitted is None:
            return t
        hits = np.flatnonzero(np.abs(fitted - t) <= 1e-9)
        if hits.size == 0:
            values = ", ".join(f"{v:g}" for v in fitted)
            what = "τ = 1.0 (used when tau is None)" if tau is None else f"τ = {t:g}"
            raise ConfigError(
                f"This {type(self).__name__} has no model for {what}; it was fitted for τ in "
                f"[{values}]. Add {t:g} to the 'taus' parameter before calling fit.")
        # The fitted value itself, so 0.1 + 0.2 uses the readout fitted at 0.3.
        return float(fitted[hits[0]])

    def _checked_taus(self, taus: Any) -> np.ndarray:
        taus_arr = check_taus(taus)
        return np.array([self._resolve_tau(float(t)) for t in taus_arr])

    def _scores(self, X: Any, tau: Any) -> tuple[np.ndarray, FloatArray]:
        events = self._checked_events(X)
        t = self._resolve_tau(tau)
        labels, proba = self._predict_tau(events, t)
        return np.asarray(labels, dtype=np.int64), finite_probabilities(proba, self)

    def predict_with_proba_taus(self, X: Any, taus: Sequence[float]) -> tuple[np.ndarray,
                                                                               FloatArray]:
        """Labels and probabilities of every event's τ-prefix, for every τ.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
            Full events X_k; each τ-prefix X_k^τ (first max(1, ceil(τ·L_k)) samples) is
            cut here and encoded from its own samples only.
        taus : sequence of float
            Strictly increasing observation fractions in (0, 1].

        Returns
        -------
        labels : ndarray of int, shape (n_taus, n_events)
            The method's own decision at each τ (1 = give).
        proba : ndarray of shape (n_taus, n_events, 2)
            P(keep), P(give) at each τ.
        """
        events = self._checked_events(X)
        taus_arr = self._checked_taus(taus)
        labels = np.empty((taus_arr.size, len(events)), dtype=np.int64)
        proba = np.empty((taus_arr.size, len(events), 2), dtype=np.float64)
        for t, tau in enumerate(taus_arr):
            labels[t], proba[t] = self._predict_tau(truncate_events(events, float(tau)),
                                                    float(tau))
        return labels, finite_probabilities(proba, self, taus_arr)

    def predict_proba_taus(self, X: Any, taus: Sequence[float]) -> FloatArray:
        """P(keep), P(give) of every event's τ-prefix for every τ: (n_taus, n_events, 2)."""
        return self.predict_with_proba_taus(X, taus)[1]

    def predict(self, X: Any, tau: float | None = None) -> np.ndarray:
        """Labels (1 = give, 0 = keep) of observed events by the method's own rule.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
            Observed events X_k^τ, already cut (or whole events).
        tau : float in (0, 1], optional
            The observed fraction; picks the readout trained at that τ (1 when None).

        Returns
        -------
        ndarray of int, shape (n_events,)
        """
        return self._scores(X, tau)[0]

    def predict_proba(self, X: Any, tau: float | None = None) -> FloatArray:
        """P(keep), P(give) of observed events, shape (n_events, 2); `tau` as in `predict`."""
        return self._scores(X, tau)[1]


class EncodedPrefixMixin:
    """The contract for methods whose per-τ readout sees only `feature_extractor_`'s output.

    Such a method implements `_predict_encoded(encoded, tau)` (the τ-prefixes' encodings →
    labels, P) instead of `_predict_tau`; `predict_with_proba_taus` then encodes every
    τ-prefix of an event in one pass (`FeatureExtractor.transform_prefixes`, bit-identical
    to encoding each cut prefix on its own), so its result equals cutting each prefix and
    calling `predict_proba(X^τ, tau=τ)`. Put it before `EarlyPredictionMixin` in the bases.
    """

    def _predict_encoded(self, encoded: list[FloatArray], tau: float) -> tuple[np.ndarray,
                                                                               FloatArray]:
        raise NotImplementedError  # pragma: no cover - each method implements it

    def _predict_tau(self, X: list[FloatArray], tau: float) -> tuple[np.ndarray, FloatArray]:
        return self._predict_encoded(self.feature_extractor_.transform(X), tau)

    def predict_with_proba_taus(self, X: Any, taus: Sequence[float]) -> tuple[np.ndarray,
                                                                               FloatArray]:
        """Labels and probabilities of every event's τ-prefix for every τ.

        Returns
        -------
        labels : ndarray of shape (n_taus, n_events), int
        proba : ndarray of shape (n_taus, n_events, 2)
        """
        events = self._checked_events(X)
        taus_arr = self._checked_taus(taus)
        labels = np.empty((taus_arr.size, len(events)), dtype=np.int64)
        proba = np.empty((taus_arr.size, len(events), 2), dtype=np.float64)
        encoded = self.feature_extractor_.transform_prefixes(events, taus_arr)
        for t, tau in enumerate(taus_arr):
            labels[t], proba[t] = self._predict_encoded(encoded[t], float(tau))
        return labels, finite_probabilities(proba, self, taus_arr)
