"""`StreamingPredictor`: a fitted model's P(give) and decisions, sample by sample.

The predictor wraps a fitted estimator and never refits it or re-implements its math: the
P(give) it reports for the samples it holds is the model's own ``predict_proba`` of exactly
those samples, so a recording played through it sample by sample gives, bit for bit, the
offline prediction of the same prefixes (docs/architecture.md, "Streaming"). All causal
state (EWMA from the first sample, the filter alignment, the z-score and quantiser with
the fitted statistics) is the model's, applied to the samples held. In event mode a model
that offers ``start_prefix()`` (CTTM) extends its previous prefix's state by each new
sample instead (`cttm.models.cttm.CTTMPrefixState`: each network's state after the
samples that are final, copied before the silent tail), with the same P(give), bit for
bit. No LSL here.

Two modes (`StreamingSpec.mode`):

event
    An onset is given (`onset`, e.g. from a Markers stream). From then on every sample
    gives P(give) of the prefix of the n samples since the onset, until the event ends
    (`end`, the next onset, or `max_samples`) or a decision is made. Offline a model is
    chosen by τ = n / L, and L is unknown while the event is under way, so the streaming
    model fixes a schedule τ(n) when it is built: for n samples since onset, the fitted τ
    whose training prefixes are closest in length to n, over the training events still
    under way at n (L_k ≥ n): τ(n) = argmin_τ mean_k |max(1, ⌈τ·L_k⌉) − n|, ties to the
    smaller τ (`tau_schedule`). The prefix itself is always the n samples; only the
    choice of the per-τ readout uses τ(n).
window
    No onset. After every `hop_samples`, the last `window_samples` samples are one prefix,
    predicted by a model trained at τ = 1 on windows cut from continuous training
    recordings (`cttm.stream.online.window_training_set`).

A `TriggerPolicy` turns P(give) into decisions: threshold, minimum samples since onset
(event mode), hold-off after a decision (window mode). Samples flagged invalid (a stale
stream, NaN/inf; see `cttm.stream.grid`) are never predicted on: in event mode they end
the event's predictions, in window mode no window holding one is predicted.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from cttm._prefix import prefix_length
from cttm.config import MAX_EVENT_SAMPLES
from cttm.exceptions import ConfigError, DataError, ModelOutputError

__all__ = [
    "NO_DECISION",
    "Decision",
    "StreamingPredictor",
    "StreamingSpec",
    "TriggerPolicy",
    "tau_schedule",
]

_TOLERANCE_S = 1e-6  # onset/end marker times vs sample times, as segmentation uses
MODES = ("event", "window")


@dataclass(frozen=True, kw_only=True)
class TriggerPolicy:
    """When P(give) becomes a decision.

    threshold : give when P(give) ≥ threshold (default 0.5).
    min_samples : event mode, no decision before this many samples since onset (default 2,
        0.1 s at 20 Hz: one sample is too little to be told apart from operating).
    holdoff_s : window mode, no decision within this time after the last one (the
        refractory period; default 2 s, about one request plus the delivery it starts).
    rearm_fraction : window mode, hysteresis: after a decision, none until P(give) has
        fallen below ``rearm_fraction × threshold`` (None, the default: no hysteresis;
        docs/methods.md §10).
    selection : how the threshold was chosen (`cttm.stream.trigger.choose_threshold`: the
        operating goal and the inner operating point), or None when it was given.
    """

    threshold: float = 0.5
    min_samples: int = 2
    holdoff_s: float = 2.0
    rearm_fraction: float | None = None
    selection: Mapping[str, Any] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if not (isinstance(self.threshold, int | float) and 0.0 < self.threshold <= 1.0):
            raise ConfigError(f"The 'threshold' parameter must be in (0, 1]. Got "
                              f"{self.threshold!r}.")
        if not (isinstance(self.min_samples, int) and self.min_samples >= 1):
            raise ConfigError(f"The 'min_samples' parameter must be an int >= 1. Got "
                              f"{self.min_samples!r}.")
        if not (isinstance(self.holdoff_s, int | float) and self.holdoff_s >= 0
                and math.isfinite(self.holdoff_s)):
            raise ConfigError(f"The 'holdoff_s' parameter must be a number >= 0. Got "
                              f"{self.holdoff_s!r}.")
        r = self.rearm_fraction
        if r is not None and not (isinstance(r, int | float) and 0.0 <= r <= 1.0):
            raise ConfigError(f"The 'rearm_fraction' parameter must be in [0, 1] or None. "
                              f"Got {r!r}.")

    def fires(self, p_give: float, *, n_samples: int, time_s: float,
              last_decision_s: float, armed: bool = True) -> bool:
        """Whether P(give) at this sample is a decision (the one rule, online and offline).

        `armed` is the hysteresis state (`rearms`): False from a decision until P(give)
        has fallen below the re-arm level."""
        if not p_give >= self.threshold:  # NaN never fires
            return False
        if n_samples < self.min_samples or not armed:
            return False
        return not time_s - last_decision_s < self.holdoff_s - 1e-9

    def rearms(self, p_give: float) -> bool:
        """Whether P(give) re-arms the trigger after a decision (always without hysteresis;
        NaN, no prediction, never does)."""
        if self.rearm_fraction is None:
            return True
        return bool(p_give < self.rearm_fraction * self.threshold)

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["selection"] = None if self.selection is None else dict(self.selection)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TriggerPolicy:
        rearm = data.get("rearm_fraction")
        selection = data.get("selection")
        return cls(threshold=float(data["threshold"]), min_samples=int(data["min_samples"]),
                   holdoff_s=float(data["holdoff_s"]),
                   rearm_fraction=None if rearm is None else float(rearm),
                   selection=None if selection is None else dict(selection))

    def describe(self) -> str:
        text = (f"threshold {self.threshold:g}, min {self.min_samples} samples, hold-off "
                f"{self.holdoff_s:g} s")
        if self.rearm_fraction is not None:
            text += f", re-arm below {self.rearm_fraction * self.threshold:.3g}"
        if self.selection is not None and "max_false_per_min" in self.selection:
            text += (f" (chosen for ≤ {self.selection['max_false_per_min']:g} false gives / "
                     "min on held-out training subjects)")
        return text


def tau_schedule(lengths: Sequence[int], taus: Sequence[float], max_samples: int) -> tuple[
        float, ...]:
    """τ(n) for n = 1 … max_samples: the fitted τ whose training prefixes match n best.

    For each n, over the training events with L_k ≥ n (all events when none), the τ
    minimising mean_k |max(1, ⌈τ·L_k⌉) − n|; ties go to the smaller τ.

    Examples
    --------
    >>> tau_schedule([10, 20], [0.5, 1.0], 4)
    (0.5, 0.5, 0.5, 0.5)
    >>> tau_schedule([10, 10], [0.5, 1.0], 12)[-4:]
    (1.0, 1.0, 1.0, 1.0)
    """
    L = np.asarray(lengths, dtype=np.int64)
    t = np.asarray(taus, dtype=np.float64)
    if L.size == 0 or t.size == 0:
        raise DataError("tau_schedule needs training lengths and fitted τ.")
    if not isinstance(max_samples, int | np.integer) or max_samples < 1:
        raise ConfigError(f"max_samples must be an int >= 1. Got {max_samples!r}.")
    prefix = np.array([[prefix_length(int(length), float(tau)) for length in L] for tau in t])
    out = []
    for n in range(1, int(max_samples) + 1):
        under_way = L >= n
        cols = under_way if under_way.any() else np.ones_like(under_way)
        cost = np.abs(prefix[:, cols] - n).mean(axis=1)
        out.append(float(t[int(np.argmin(cost))]))  # argmin keeps the first (smaller) τ
    return tuple(out)


@dataclass(frozen=True, kw_only=True)
class StreamingSpec:
    """How a fitted model is used live; saved with the model (`to_dict` / `from_dict`).

    mode : "event" or "window".
    channel_names : the model's M input channels, in its column order.
    sample_rate_hz : the model's grid rate.
    policy : TriggerPolicy.
    max_samples : event mode, the longest prefix predicted (the training events' cap).
    taus : τ the model has readouts for.
    tau_for_n : event mode, τ(n) for n = 1 … max_samples (`tau_schedule`).
    window_samples, hop_samples : window mode, W and the hop between windows.
    method : the method name (for descriptions).
    """

    mode: str
    channel_names: tuple[str, ...]
    sample_rate_hz: float
    policy: TriggerPolicy = field(default_factory=TriggerPolicy)
    max_samples: int = MAX_EVENT_SAMPLES
    taus: tuple[float, ...] = (1.0,)
    tau_for_n: tuple[float, ...] | None = None
    window_samples: int | None = None
    hop_samples: int = 1
    method: str = ""

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"The 'mode' parameter must be 'event' or 'window'. Got "
                              f"{self.mode!r}.")
        if not (math.isfinite(self.sample_rate_hz) and self.sample_rate_hz > 0):
            raise ConfigError(f"sample_rate_hz must be positive. Got {self.sample_rate_hz}.")
        if self.mode == "event":
            if self.tau_for_n is None or len(self.tau_for_n) != self.max_samples:
                raise ConfigError("Event mode needs tau_for_n with one τ per n = 1 … "
                                  f"max_samples ({self.max_samples}).")
            unknown = sorted({t for t in self.tau_for_n
                              if not np.any(np.isclose(self.taus, t, rtol=0, atol=1e-9))})
            if unknown:
                raise ConfigError(f"tau_for_n uses τ {unknown} that the model has no readout "
                                  f"for (it has {list(self.taus)}).")
        else:
            W = self.window_samples
            if not (isinstance(W, int) and 1 <= W <= self.max_samples):
                raise ConfigError(f"Window mode needs window_samples in [1, {self.max_samples}]."
                                  f" Got {W!r}.")
            if not (isinstance(self.hop_samples, int) and self.hop_samples >= 1):
                raise ConfigError(f"hop_samples must be an int >= 1. Got {self.hop_samples!r}.")
            if not np.any(np.isclose(self.taus, 1.0, rtol=0, atol=1e-9)):
                raise ConfigError("A window-mode model needs a readout at τ = 1.")
            if self.policy.min_samples > W:
                raise ConfigError(
                    f"The policy's min_samples ({self.policy.min_samples}) exceeds the "
                    f"window of {W} samples, so window mode would never decide. Give "
                    f"min_samples at most {W} (it counts samples since an onset in event "
                    "mode) or a longer window.")

    def tau_at(self, n_samples: int) -> float:
        """The readout τ for a prefix of n samples (event mode) or a window (τ = 1)."""
        if self.mode == "window":
            return 1.0
        assert self.tau_for_n is not None
        return self.tau_for_n[n_samples - 1]

    def with_policy(self, policy: TriggerPolicy) -> StreamingSpec:
        data = self.to_dict()
        data["policy"] = policy.to_dict()
        return StreamingSpec.from_dict(data)

    def to_dict(self) -> dict[str, Any]:
        return {
            "mode": self.mode, "channel_names": list(self.channel_names),
            "sample_rate_hz": float(self.sample_rate_hz), "policy": self.policy.to_dict(),
            "max_samples": int(self.max_samples), "taus": [float(t) for t in self.taus],
            "tau_for_n": None if self.tau_for_n is None else [float(t) for t in self.tau_for_n],
            "tau_rule": ("tau_for_n[n-1] = argmin_tau mean over training events with L >= n "
                         "of |max(1, ceil(tau*L)) - n|, ties to the smaller tau")
            if self.mode == "event" else "window: tau = 1",
            "window_samples": self.window_samples, "hop_samples": int(self.hop_samples),
            "method": self.method,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> StreamingSpec:
        try:
            return cls(
                mode=str(data["mode"]), channel_names=tuple(str(c) for c in
                                                            data["channel_names"]),
                sample_rate_hz=float(data["sample_rate_hz"]),
                policy=TriggerPolicy.from_dict(data["policy"]),
                max_samples=int(data["max_samples"]),
                taus=tuple(float(t) for t in data["taus"]),
                tau_for_n=None if data.get("tau_for_n") is None
                else tuple(float(t) for t in data["tau_for_n"]),
                window_samples=None if data.get("window_samples") is None
                else int(data["window_samples"]),
                hop_samples=int(data.get("hop_samples", 1)), method=str(data.get("method", "")),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"Streaming settings are incomplete or malformed ({exc}).") \
                from None


NO_DECISION = -1  # the label of an event that ended without any prediction to go on
_WORDS = {1: "give", 0: "keep", NO_DECISION: "none"}


@dataclass(frozen=True)
class Decision:
    """A decision: the time of the last sample used, its label, P(give), samples used and
    the event's onset (event mode).

    label 1 (give) is the policy's decision. In event mode an event that ends without
    one is reported too (`StreamingPredictor.take_event_ends`): label 0 (keep) with the
    last P(give) when it was predicted on, `NO_DECISION` (none, P(give) NaN) when nothing
    could be predicted to the end (stale or non-finite data, or no sample at all); its
    time is the event's end.
    """

    time_s: float
    label: int
    p_give: float
    n_samples: int
    onset_s: float | None = None

    def marker(self) -> str:
        """The text pushed on the decisions stream, e.g. ``give p=0.83 n=7 onset=12.350000``
        (``n`` samples used; ``onset`` in event mode; no ``p`` for none)."""
        parts = [_WORDS.get(self.label, str(self.label))]
        if math.isfinite(self.p_give):
            parts.append(f"p={self.p_give:.2f}")
        parts.append(f"n={self.n_samples}")
        if self.onset_s is not None:  # µs: the onset marker's own time, to match it
            parts.append(f"onset={self.onset_s:.6f}")
        return " ".join(parts)


class StreamingPredictor:
    """P(give) and decisions of a fitted model on a live sample stream (module docstring).

    Parameters
    ----------
    model : fitted estimator
        Anything with ``predict_proba(X_observed, tau=τ)`` (every cttm estimator).
    spec : StreamingSpec
    incremental : bool, default True
        Event mode: extend the model's state by each new sample where the model offers
        ``start_prefix()`` (CTTM: `cttm.models.cttm.CTTMPrefixState`) instead of predicting
        the whole prefix again; the same P(give), bit for bit. Window mode always predicts
        the window (its first sample changes with every hop, and the EWMA starts there).

    Attributes
    ----------
    probabilities : ndarray
        P(give) of each sample of the last `update` (NaN where none was predicted).
    status : str
        What the predictor is doing (shown by the live view).
    n_predictions : int
    """

    def __init__(self, model: Any, spec: StreamingSpec, *, incremental: bool = True) -> None:
        if not hasattr(model, "predict_proba"):
            raise ConfigError(f"{type(model).__name__} has no predict_proba; pass a fitted "
                              "cttm estimator.")
        self.model = model
        self.spec = spec
        self.incremental = bool(incremental)
        self.n_channels = len(spec.channel_names)
        # the model's incremental prefix state, where it has one: made once (it holds the
        # networks' memory) and cleared at every onset
        start = getattr(model, "start_prefix", None)
        self._prefix: Any = (start() if start is not None and self.incremental
                             and spec.mode == "event" else None)
        self.reset()

    # -- state ---------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget every sample, onset and decision (e.g. after a grid restart)."""
        keep = self.spec.max_samples if self.spec.mode == "event" else self.spec.window_samples
        self._history: deque[tuple[float, np.ndarray, bool]] = deque(maxlen=int(keep))
        self._event: list[np.ndarray] | None = None
        self._event_onset: float | None = None
        self._event_end: float | None = None
        self._event_open = False  # predicting for the current event
        self._pending_onset: float | None = None
        self._since_reset = 0
        self._last_decision_s = -math.inf
        self._armed = True  # the policy's hysteresis (window mode)
        # the current event's outcome, until it is a give or reported at its end
        self._outcome_pending = False
        self._last_p = math.nan
        self._event_ends: list[Decision] = []
        self.probabilities = np.empty(0)
        self.status = "waiting for an onset" if self.spec.mode == "event" else "filling window"
        self.n_predictions = 0

    @property
    def n_event_samples(self) -> int:
        """Samples since the current event's onset (event mode; 0 without an event)."""
        return 0 if self._event is None else len(self._event)

    # -- events --------------------------------------------------------------------------
    def onset(self, time_s: float) -> list[Decision]:
        """An event starts at `time_s` (event mode). Samples already held from that time
        on are taken at once (an onset marker may arrive after its first samples)."""
        if self.spec.mode != "event":
            raise ConfigError("onset() is for event mode; this model runs in window mode.")
        self._record_end(float(time_s))  # an event still open ends where the next starts
        self._event = []
        self._outcome_pending = True
        self._last_p = math.nan
        if self._prefix is not None:
            self._prefix.clear()
        self._event_onset = float(time_s)
        self._event_end = None
        self._event_open = True
        self.status = f"event from {time_s:.3f}"
        decisions = []
        for t, row, valid in list(self._history):
            if t >= time_s - _TOLERANCE_S:
                _p, decision = self._event_step(t, row, valid)
                if decision is not None:
                    decisions.append(decision)
        return decisions

    def end(self, time_s: float) -> None:
        """The current event ends at `time_s`: samples from then on are not part of it."""
        if self._event is not None:
            self._event_end = float(time_s)

    def take_event_ends(self) -> list[Decision]:
        """The events that ended without a give since the last call, as keep or none
        decisions at their end (`Decision`); event mode. A reset forgets an open event."""
        out, self._event_ends = self._event_ends, []
        return out

    def _record_end(self, time_s: float, *, dropped: bool = False) -> None:
        if not self._outcome_pending:
            return
        self._outcome_pending = False
        n = 0 if self._event is None else len(self._event)
        if dropped or math.isnan(self._last_p):
            self._event_ends.append(Decision(time_s, NO_DECISION, math.nan, n,
                                             self._event_onset))
        else:
            self._event_ends.append(Decision(time_s, 0, self._last_p, n, self._event_onset))

    # -- samples -------------------------------------------------------------------------
    def update(self, samples: Any, timestamps: Any, valid: Any = None) -> list[Decision]:
        """Feed new grid samples; returns the decisions they produced (zero or more).

        Parameters
        ----------
        samples : array-like of shape (k, M)
            In the model's channel order (`spec.channel_names`).
        timestamps : array-like of shape (k,)
            Seconds (LSL time live, recording time offline).
        valid : array-like of bool, shape (k,), optional
            False for samples built from stale or non-finite data (`cttm.stream.grid`);
            default: the samples that are all finite.
        """
        X = np.asarray(samples, dtype=np.float64)
        if X.ndim == 1:
            X = X[None, :]
        times = np.asarray(timestamps, dtype=np.float64).reshape(-1)
        if X.ndim != 2 or X.shape[1] != self.n_channels or X.shape[0] != times.size:
            raise DataError(
                f"update expects samples of shape (k, {self.n_channels}) and k timestamps "
                f"(the model's channels: {', '.join(self.spec.channel_names[:3])}, ...). "
                f"Got samples {X.shape} and {times.size} timestamps."
            )
        ok = np.isfinite(X).all(axis=1)
        if valid is not None:
            ok &= np.asarray(valid, dtype=bool).reshape(-1)
        probs = np.full(times.size, np.nan)
        decisions: list[Decision] = []
        for i in range(times.size):
            p, decision = self.step(X[i], float(times[i]), bool(ok[i]))
            probs[i] = p
            if decision is not None:
                decisions.append(decision)
        self.probabilities = probs
        return decisions

    def step(self, sample: np.ndarray, time_s: float, valid: bool = True) -> tuple[
            float, Decision | None]:
        """One grid sample: (P(give) or NaN, the decision it produced or None)."""
        # A copy: the caller may refill its buffer for the next sample.
        sample = np.array(sample, dtype=np.float64).reshape(-1)
        self._history.append((time_s, sample, valid))
        self._since_reset += 1
        if self.spec.mode == "window":
            return self._window_step(time_s)
        if self._event_end is not None and time_s >= self._event_end - _TOLERANCE_S:
            self._record_end(self._event_end)
            self._close_event("event ended")
        if self._event is None or not self._event_open:
            return math.nan, None
        if self._event_onset is not None and time_s < self._event_onset - _TOLERANCE_S:
            return math.nan, None
        return self._event_step(time_s, sample, valid)

    def _close_event(self, why: str) -> None:
        if self._event_open:
            self.status = why
        self._event_open = False
        self._event_end = None

    def _event_step(self, time_s: float, sample: np.ndarray, valid: bool) -> tuple[
            float, Decision | None]:
        assert self._event is not None
        if not valid:
            self._event_open = False
            self.status = f"event dropped: stale or non-finite data at {time_s:.3f}"
            self._record_end(time_s, dropped=True)
            return math.nan, None
        if len(self._event) >= self.spec.max_samples:
            self._record_end(time_s)
            self._close_event(f"event longer than {self.spec.max_samples} samples")
            return math.nan, None
        self._event.append(sample)
        n = len(self._event)
        if self._prefix is not None:
            self._prefix.extend(sample)
            p = self._checked(float(self._prefix.predict_proba(self.spec.tau_at(n))[1]), n)
        else:
            p = self._predict(np.vstack(self._event), self.spec.tau_at(n))
        self._last_p = p
        if self.spec.policy.fires(p, n_samples=n, time_s=time_s,
                                  last_decision_s=-math.inf):
            self._event_open = False
            self._outcome_pending = False
            self.status = f"decided give at n = {n}"
            self._last_decision_s = time_s
            return p, Decision(time_s, 1, p, n, self._event_onset)
        return p, None

    def _window_step(self, time_s: float) -> tuple[float, Decision | None]:
        W = int(self.spec.window_samples or 0)
        if len(self._history) < W:
            self.status = f"filling window ({len(self._history)}/{W})"
            return math.nan, None
        if (self._since_reset - W) % self.spec.hop_samples:
            return math.nan, None
        rows = list(self._history)
        if not all(v for _, _, v in rows):
            self.status = "window holds stale or non-finite data"
            return math.nan, None
        p = self._predict(np.vstack([r for _, r, _ in rows]), 1.0)
        self.status = "predicting"
        policy = self.spec.policy
        if not self._armed and policy.rearms(p):
            self._armed = True
        if policy.fires(p, n_samples=W, time_s=time_s, last_decision_s=self._last_decision_s,
                        armed=self._armed):
            self._last_decision_s = time_s
            self._armed = False
            return p, Decision(time_s, 1, p, W, None)
        return p, None

    def _predict(self, prefix: np.ndarray, tau: float) -> float:
        return self._checked(float(self.model.predict_proba([prefix], tau=tau)[0, 1]),
                             len(prefix))

    def _checked(self, p: float, n_samples: int) -> float:
        self.n_predictions += 1
        if not math.isfinite(p):  # NaN would read as "no decision", never as an error
            raise ModelOutputError(
                f"This {type(self.model).__name__} gave a non-finite P(give) ({p}) for a "
                f"prefix of {n_samples} samples: its fitted state cannot give "
                "probabilities, so the predictor stops.")
        return p
