"""`FeatureExtractor`: EWMA → z-score → filter bank → χ² selection, fitted on training events.

The estimator chains §V-B's front end on ragged batches of event matrices. `fit` sees the
training subjects only (per fold) and learns the z-score statistics and the selected
encodings; `transform` applies them to each event on its own, so an event's features depend
on that event's samples and the fitted state only — never on other events in the batch,
and for a τ-prefix never on samples after the cut (see `cttm.features.filterbank`).
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin

from cttm._prefix import prefix_length
from cttm._types import FloatArray
from cttm._validation import check_events, check_fitted, check_labels, check_taus
from cttm.config import FeatureConfig, PreprocessConfig
from cttm.exceptions import ConfigError, DataError
from cttm.features.filterbank import apply_filter, encoding_names, filter_bank, filter_reach
from cttm.features.selection import rank_encodings
from cttm.features.smoothing import ewma, fit_standardizer, standardize

__all__ = ["FeatureExtractor"]


class _EncodingPlan(NamedTuple):
    """Which (channel, filter) pairs the selected encodings are, and each filter's reach."""

    parts: tuple[tuple[int, str], ...]
    channels: list[int]
    alignment: str
    reach: dict[str, tuple[int, int]]

_FITTED = ("selected_names_", "mean_", "scale_", "n_channels_in_")


class FeatureExtractor(TransformerMixin, BaseEstimator, auto_wrap_output_keys=None):
    """EWMA smoothing, z-score, 6-filter bank and χ² selection of m encodings (§V-B).

    Parameters
    ----------
    preprocess : PreprocessConfig, optional
        EWMA weight (0.2) and whether to z-score. The EWMA runs over each event given to
        `fit`/`transform` (z_0 = the event's first sample); pass ``ewma_weight=1.0`` when
        the recordings were already smoothed upstream. Events are cut to length when they
        are segmented (`cttm.data.segment`), not here.
    features : FeatureConfig, optional
        Filters, m (``n_selected`` = 10), binning ("kmeans" = exact 2-means), a fixed list
        of encodings instead of χ² selection, and the filter alignment.
    channel_names : sequence of str, optional
        Names of the M channels; default ``ch0 … ch{M−1}``.

    Attributes
    ----------
    n_channels_in_ : int
        M seen in `fit`; also `n_features_in_`.
    feature_names_in_ : ndarray of str, shape (M,)
        Channel names.
    mean_, scale_ : ndarray of shape (M,)
        z-score statistics of the smoothed training frames (mean 0 / scale 1 when
        ``standardize=False``).
    encoding_names_ : list of str
        All M·F encoding names ``<channel>_<filter>``, channel-major.
    ranking_ : pandas.DataFrame or None
        χ² table of all encodings (rank, name, channel, filter, chi2), best first; None
        when a fixed list is used and `fit` got no labels.
    selected_names_ : list of str
        The m encodings `transform` returns, in output order (χ² rank, or the fixed list's
        order).
    selected_indices_ : ndarray of int, shape (m,)
        Their positions in `encoding_names_`.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> X = [rng.normal(size=(12, 3)) for _ in range(6)]
    >>> y = np.array([0, 1, 0, 1, 0, 1])
    >>> fe = FeatureExtractor(features=FeatureConfig(n_selected=4)).fit(X, y)
    >>> [Z.shape for Z in fe.transform(X[:2])]
    [(12, 4), (12, 4)]
    >>> fe.get_feature_names_out().shape
    (4,)
    """

    def __init__(
        self,
        preprocess: PreprocessConfig | None = None,
        features: FeatureConfig | None = None,
        channel_names: Sequence[str] | None = None,
    ) -> None:
        self.preprocess = preprocess
        self.features = features
        self.channel_names = channel_names

    # -- configuration -------------------------------------------------------------------
    def _configs(self) -> tuple[PreprocessConfig, FeatureConfig]:
        pre = PreprocessConfig() if self.preprocess is None else self.preprocess
        feat = FeatureConfig() if self.features is None else self.features
        if not isinstance(pre, PreprocessConfig):
            raise ConfigError(
                f"The 'preprocess' parameter must be a PreprocessConfig or None. Got "
                f"{type(pre).__name__}."
            )
        if not isinstance(feat, FeatureConfig):
            raise ConfigError(
                f"The 'features' parameter must be a FeatureConfig or None. Got "
                f"{type(feat).__name__}."
            )
        return pre, feat

    def _channel_names(self, n_channels: int) -> list[str]:
        if self.channel_names is None:
            return [f"ch{i}" for i in range(n_channels)]
        if isinstance(self.channel_names, str):
            raise ConfigError(
                "The 'channel_names' parameter must be a sequence of str, not one str. "
                f"Got {self.channel_names!r}."
            )
        names = [str(n) for n in self.channel_names]
        if len(names) != n_channels:
            raise DataError(
                f"channel_names has {len(names)} names but X has {n_channels} channels."
            )
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise DataError(f"channel_names must be unique. Got duplicates {dupes}.")
        return names

    # -- preprocessing -------------------------------------------------------------------
    def _smooth(self, events: list[FloatArray], weight: float) -> list[FloatArray]:
        return [ewma(x, weight) for x in events]

    # -- estimator API -------------------------------------------------------------------
    def fit(self, X: Sequence[Any], y: Any = None) -> FeatureExtractor:
        """Fit z-score statistics and select encodings on training events.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
            Training event matrices X_k (§III), training subjects only.
        y : array-like of int, shape (n_events,)
            Event labels (1 = give, 0 = keep); each frame takes its event's label for the
            χ² test. Optional only with ``FeatureConfig.fixed_features``.

        Returns
        -------
        self
        """
        events = check_events(X)
        return self._fit_pieces(events, y, [(k, x.shape[0]) for k, x in enumerate(events)])

    def fit_prefixes(self, X: Sequence[Any], y: Any, taus: Sequence[float]) -> FeatureExtractor:
        """Fit on the τ-prefixes of the training events pooled over `taus`.

        Equal bit for bit to ``fit([p for τ in taus for p in truncate_events(X, τ)],
        np.tile(y, len(taus)))``, the pooled-prefix statistics and χ² ranking of
        `cttm.models.cttm_plus`, but each event is smoothed, z-scored and filtered once:
        as in `transform_prefixes`, only the last rows of a prefix whose filter outputs
        read its cut are filtered again from the prefix's own samples.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
            Full training events, training subjects only.
        y : array-like of int, shape (n_events,)
            Event labels (optional only with ``FeatureConfig.fixed_features``).
        taus : sequence of float in (0, 1]
            Observation fractions; the prefix rule is `cttm._prefix.prefix_length`.
        """
        events = check_events(X)
        taus_arr = check_taus(taus)
        pieces = [(k, prefix_length(x.shape[0], float(tau)))
                  for tau in taus_arr for k, x in enumerate(events)]
        return self._fit_pieces(events, y, pieces)

    def _fit_pieces(self, events: list[FloatArray], y: Any,
                    pieces: list[tuple[int, int]]) -> FeatureExtractor:
        """Fit on the prefixes (event k, first `cut` samples) listed, in that order."""
        pre, feat = self._configs()
        n_channels = events[0].shape[1]
        channels = self._channel_names(n_channels)
        labels = None if y is None else check_labels(y, len(events))
        if labels is None and feat.fixed_features is None:
            raise DataError(
                "y is required to select encodings by χ²: pass the label (1 = give, 0 = keep) "
                "of every event, or set FeatureConfig.fixed_features."
            )
        names = encoding_names(channels, feat.filters)
        if feat.fixed_features is None and feat.n_selected > len(names):
            raise ConfigError(
                f"The 'n_selected' parameter ({feat.n_selected}) exceeds the {len(names)} "
                f"encodings of {n_channels} channel(s) × {len(feat.filters)} filter(s)."
            )

        # EWMA is causal: a prefix's smoothed samples are the full event's first ones.
        smoothed = self._smooth(events, pre.ewma_weight)
        if pre.standardize:
            piece_of = [k for k, _ in pieces]
            starts = np.cumsum([0] + [cut for _, cut in pieces])

            def locate(i: int, m: int) -> str:
                p = int(np.searchsorted(starts, i, side="right")) - 1
                k, j = piece_of[p], i - int(starts[p])
                return f"event {k}, sample {j} (value {events[k][j, m]:.6g})"

            mean, scale = fit_standardizer(
                np.concatenate([smoothed[k][:cut] for k, cut in pieces], axis=0),
                channel_names=channels, locate=locate)
        else:
            mean, scale = np.zeros(n_channels), np.ones(n_channels)

        ranking = None
        if labels is not None:
            if np.unique(labels).size < 2 and feat.fixed_features is None:
                raise DataError(
                    f"y holds only class {int(labels[0])}; χ² selection needs events of both "
                    "classes (1 = give, 0 = keep)."
                )
            encoded = self._encoded_pieces(smoothed, pieces, mean, scale, feat)
            frame_labels = np.repeat(labels[[k for k, _ in pieces]], [c for _, c in pieces])
            ranking = rank_encodings(encoded, frame_labels, names, binning=feat.binning)

        if feat.fixed_features is not None:
            selected = self._check_fixed(feat.fixed_features, names)
        elif ranking is not None:  # always set here: labels are required without a list
            selected = list(ranking["name"].iloc[: feat.n_selected])

        index = {n: i for i, n in enumerate(names)}
        self.n_channels_in_ = n_channels
        self.n_features_in_ = n_channels
        self.feature_names_in_ = np.asarray(channels, dtype=object)
        self.mean_ = mean
        self.scale_ = scale
        self.encoding_names_ = names
        self.ranking_ = ranking
        self.selected_names_ = selected
        self.selected_indices_ = np.array([index[n] for n in selected], dtype=np.int64)
        return self

    @staticmethod
    def _encoded_pieces(smoothed: list[FloatArray], pieces: list[tuple[int, int]],
                        mean: FloatArray, scale: FloatArray,
                        feat: FeatureConfig) -> FloatArray:
        """All encodings of every listed prefix, stacked in order: (Σ cut, M·F).

        Equal bit for bit to stacking ``filter_bank(standardize(smoothed[k][:cut]))``, but
        each event is filtered once: filter outputs that read no sample at or past a cut
        are the full event's, and only the last `after` rows of a prefix (the reach past
        t of the widest filter) are filtered again, batched over prefixes of equal window.
        Column-major, so the χ² binarisation reads each encoding contiguously.
        """
        filters, alignment = feat.filters, feat.filter_alignment
        reach = [filter_reach(f, alignment=alignment) for f in filters]
        before, after = max(r[0] for r in reach), max(r[1] for r in reach)
        window = before + after
        n_enc = smoothed[0].shape[1] * len(filters)
        offsets = np.cumsum([0] + [cut for _, cut in pieces])
        out = np.empty((n_enc, int(offsets[-1])))  # transposed: returned as out.T
        by_event: dict[int, list[int]] = {}
        for p, (k, _) in enumerate(pieces):
            by_event.setdefault(k, []).append(p)
        windows: list[FloatArray] = []  # equal-length windows ending at a cut
        ends: list[int] = []  # the out row each window's tail ends at
        for k, ps in by_event.items():
            z = standardize(smoothed[k], mean, scale)
            full = filter_bank(z, filters, alignment=alignment)
            n = z.shape[0]
            for p in ps:
                cut, start = pieces[p][1], int(offsets[p])
                out[:, start:start + cut] = full[:cut].T
                if cut == n or after == 0:
                    continue
                if cut >= window:
                    windows.append(z[cut - window:cut])
                    ends.append(start + cut)
                else:  # a prefix shorter than the window: filtered on its own
                    out[:, start:start + cut] = filter_bank(z[:cut], filters,
                                                            alignment=alignment).T
        chunk = 2048  # windows filtered per call (bounds the batch's memory)
        for b0 in range(0, len(windows), chunk):
            batch = np.stack(windows[b0:b0 + chunk], axis=1)  # (window, B, M)
            # filter_bank's column order (channel-major: m · F + f), for a batch.
            tails = np.stack([apply_filter(batch, f, alignment=alignment)[window - after:]
                              for f in filters], axis=3).reshape(after, batch.shape[1], n_enc)
            for b, end in enumerate(ends[b0:b0 + chunk]):
                out[:, end - after:end] = tails[:, b].T
        return out.T

    @staticmethod
    def _check_fixed(fixed: Sequence[str], names: list[str]) -> list[str]:
        fixed = [str(n) for n in fixed]
        if not fixed:
            raise ConfigError("FeatureConfig.fixed_features is empty; name at least one encoding.")
        known = set(names)
        unknown = [n for n in fixed if n not in known]
        if unknown:
            hints = []
            for n in unknown:
                close = difflib.get_close_matches(n, names, n=1)
                hints.append(f"{n!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
            raise ConfigError(
                f"FeatureConfig.fixed_features names encoding(s) not made from these channels: "
                f"{', '.join(hints)}. Encodings are named '<channel>_<filter>'."
            )
        dupes = sorted({n for n in fixed if fixed.count(n) > 1})
        if dupes:
            raise ConfigError(f"FeatureConfig.fixed_features repeats {dupes}.")
        return fixed

    def transform(self, X: Sequence[Any]) -> list[FloatArray]:
        """The selected encodings of each event (or τ-prefix), event by event.

        Each event is smoothed, z-scored with the *training* statistics and filtered on
        its own samples only, so a prefix's features never depend on samples after its
        cut (with centred filters its last 2 samples differ from the full event's).

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)

        Returns
        -------
        list of ndarray of shape (L_k, m)
            Columns in `selected_names_` order.
        """
        check_fitted(self, _FITTED)
        events, plan = self._transform_plan(X)
        out = []
        for k, z in enumerate(self._standardized(events)):
            encoded = self._encode(z, plan)
            self._check_encoded(encoded, events, k, plan)
            out.append(encoded)
        return out

    def transform_prefixes(self, X: Sequence[Any], taus: Sequence[float]) -> list[list[FloatArray]]:
        """The selected encodings of every τ-prefix of each event: ``out[t][k]``.

        Equal bit for bit to ``transform(truncate_events(X, taus[t]))[k]`` (each prefix is
        encoded from its own samples only, padded at its cut), but each event is smoothed,
        z-scored and filtered once: EWMA and z-score are causal and elementwise, and a
        filter output t that reads no sample at or past the cut (t + reach < cut) is the
        full event's; only the last `reach` rows of a prefix (2 with the centred filters,
        none with causal ones) are filtered again from the prefix's own samples.

        Parameters
        ----------
        X : sequence of ndarray of shape (L_k, M)
        taus : sequence of float in (0, 1]
            Observation fractions; the prefix rule is `cttm._prefix.prefix_length`.

        Returns
        -------
        list (one per τ) of lists (one per event) of ndarray of shape (L_k^τ, m)
        """
        check_fitted(self, _FITTED)
        taus_arr = check_taus(taus)
        events, plan = self._transform_plan(X)
        before = max(r[0] for r in plan.reach.values())
        after = max(r[1] for r in plan.reach.values())
        out: list[list[FloatArray]] = [[None] * len(events) for _ in taus_arr]  # type: ignore[list-item]
        window = before + after  # rows a prefix's re-filtered tail reads from (cut − window …)
        batch: list[FloatArray] = []  # equal-length windows, re-filtered together
        pending: list[tuple[FloatArray, int, list[int]]] = []
        for k, z in enumerate(self._standardized(events)):
            full = self._encode(z, plan)
            n = z.shape[0]
            cuts: dict[int, list[int]] = {}
            for t, tau in enumerate(taus_arr):
                cuts.setdefault(prefix_length(n, float(tau)), []).append(t)
            for cut, ts in cuts.items():
                if cut == n or after == 0:
                    enc = full[:cut]
                    self._check_encoded(enc, events, k, plan)
                    for t in ts:
                        out[t][k] = enc
                    continue
                enc = full[:cut].copy()
                if cut >= window:
                    batch.append(z[cut - window:cut])
                    pending.append((enc, k, ts))
                else:  # a prefix shorter than the window: filtered on its own
                    first = max(0, cut - after)
                    enc[first:] = self._encode(z[:cut], plan)[first:]
                    self._check_encoded(enc, events, k, plan)
                    for t in ts:
                        out[t][k] = enc
        if batch:
            # Row r of window w is row cut − window + r of its prefix; its last `after` rows
            # are the ones that read the cut's edge padding.
            tails = self._encode(np.stack(batch, axis=1), plan)[window - after:]
            for b, (enc, k, ts) in enumerate(pending):
                enc[enc.shape[0] - after:] = tails[:, b]
                self._check_encoded(enc, events, k, plan)
                for t in ts:
                    out[t][k] = enc
        return out

    # -- transform internals -------------------------------------------------------------
    def _transform_plan(self, X: Sequence[Any]) -> tuple[list[FloatArray], _EncodingPlan]:
        _, feat = self._configs()
        events = check_events(
            X, n_channels=self.n_channels_in_,
            fitted_hint="Did you apply the same FeatureExtractor?",
            estimator_name=type(self).__name__,
        )
        parts = tuple(
            (int(i) // len(feat.filters), feat.filters[int(i) % len(feat.filters)])
            for i in self.selected_indices_
        )
        channels = sorted({c for c, _ in parts})
        reach = {f: filter_reach(f, alignment=feat.filter_alignment) for _, f in parts}
        return events, _EncodingPlan(parts, channels, feat.filter_alignment, reach)

    def _standardized(self, events: list[FloatArray]):
        pre, _ = self._configs()
        for x in self._smooth(events, pre.ewma_weight):
            with np.errstate(over="ignore", invalid="ignore"):
                yield standardize(x, self.mean_, self.scale_)

    @staticmethod
    def _encode(z: FloatArray, plan: _EncodingPlan) -> FloatArray:
        """(L, m) encodings of one standardised event (L, M), or (L, B, m) of a batch."""
        filtered: dict[str, FloatArray] = {}
        cols = []
        for c, f in plan.parts:
            if f not in filtered:
                # Filter only the channels that some selected encoding needs.
                sub = np.zeros_like(z)
                sub[..., plan.channels] = apply_filter(z[..., plan.channels], f,
                                                       alignment=plan.alignment)
                filtered[f] = sub
            cols.append(filtered[f][..., c])
        return np.stack(cols, axis=-1)

    def _check_encoded(self, encoded: FloatArray, events: list[FloatArray], k: int,
                       plan: _EncodingPlan) -> None:
        if not np.all(np.isfinite(encoded)):
            i, j = np.argwhere(~np.isfinite(encoded))[0]
            m = plan.parts[j][0]
            raise DataError(
                f"Event {k} overflows the features at sample {i}: channel "
                f"'{self.feature_names_in_[m]}' holds {float(events[k][i, m]):.6g} there, "
                "too large for float64 after z-scoring and filtering. Remove or rescale "
                "the outlier."
            )

    def fit_transform(self, X: Sequence[Any], y: Any = None, **fit_params: Any) -> list[FloatArray]:
        """`fit(X, y)` then `transform(X)`."""
        return self.fit(X, y, **fit_params).transform(X)

    def get_feature_names_out(self, input_features: Any = None) -> np.ndarray:
        """Names of the m output columns, ``<channel>_<filter>``."""
        check_fitted(self, _FITTED)
        return np.asarray(self.selected_names_, dtype=object)

    # -- stored state (model files) ------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """The fitted state as named arrays (numbers and strings only), for model files.

        `from_arrays` with the same constructor parameters rebuilds an extractor whose
        `transform` is identical.
        """
        check_fitted(self, _FITTED)
        arrays = {
            "mean": np.asarray(self.mean_, dtype=np.float64),
            "scale": np.asarray(self.scale_, dtype=np.float64),
            "channels": np.asarray([str(c) for c in self.feature_names_in_], dtype=np.str_),
            "selected_indices": np.asarray(self.selected_indices_, dtype=np.int64),
        }
        if self.ranking_ is not None:
            r = self.ranking_
            arrays["ranking/rank"] = r["rank"].to_numpy().astype(np.int64)
            arrays["ranking/chi2"] = r["chi2"].to_numpy().astype(np.float64)
            arrays["ranking/name"] = np.asarray([str(v) for v in r["name"]], dtype=np.str_)
        return arrays

    @classmethod
    def from_arrays(cls, arrays: Any, *, preprocess: PreprocessConfig | None = None,
                    features: FeatureConfig | None = None,
                    channel_names: Sequence[str] | None = None) -> FeatureExtractor:
        """A fitted extractor from `to_arrays` output, every array checked (DataError).

        The encoding names, selected names and the χ² table's channel/filter columns are
        derived again from the channels and the config, so they cannot disagree.
        """
        import pandas as pd

        from cttm._validation import stored_array
        from cttm.features.filterbank import split_encoding_name

        ex = cls(preprocess=preprocess, features=features, channel_names=channel_names)
        _, feat = ex._configs()
        owner = "feature extractor"
        channels = stored_array(arrays, "channels", kind="U", shape=(None,), owner=owner)
        M = channels.shape[0]
        if M == 0 or len(set(channels.tolist())) != M:
            raise DataError(f"The stored {owner} needs M >= 1 unique channel names. Got "
                            f"{channels.tolist()[:10]}.")
        if channel_names is not None and [str(c) for c in channel_names] != channels.tolist():
            raise DataError(f"The stored {owner}'s channels differ from its 'channel_names' "
                            "parameter.")
        mean = stored_array(arrays, "mean", kind="f", shape=(M,), finite=True, owner=owner)
        scale = stored_array(arrays, "scale", kind="f", shape=(M,), finite=True, owner=owner)
        if np.any(scale <= 0):
            raise DataError(f"The stored {owner}'s z-score scales must be positive.")
        names = encoding_names(channels.tolist(), feat.filters)
        idx = stored_array(arrays, "selected_indices", kind="i", shape=(None,), owner=owner)
        if idx.size == 0 or idx.min() < 0 or idx.max() >= len(names) or \
                np.unique(idx).size != idx.size:
            raise DataError(f"The stored {owner}'s selected_indices must be distinct positions "
                            f"in [0, {len(names)}). Got {idx.tolist()[:10]}.")
        selected = [names[int(i)] for i in idx]
        if feat.fixed_features is not None and selected != [str(n) for n in feat.fixed_features]:
            raise DataError(f"The stored {owner}'s encodings {selected} differ from its "
                            "config's fixed_features.")
        if feat.fixed_features is None and idx.size != feat.n_selected:
            raise DataError(f"The stored {owner} selects {idx.size} encodings; its config "
                            f"says n_selected = {feat.n_selected}.")
        ranking = None
        if "ranking/name" in arrays:
            ranked = stored_array(arrays, "ranking/name", kind="U", shape=(None,), owner=owner)
            n = ranked.shape[0]
            if sorted(ranked.tolist()) != sorted(names):
                raise DataError(f"The stored {owner}'s χ² table does not list the encodings "
                                "of its channels.")
            parts = [split_encoding_name(str(v)) for v in ranked]
            ranking = pd.DataFrame({
                "rank": stored_array(arrays, "ranking/rank", kind="i", shape=(n,), owner=owner),
                "name": ranked.astype(object),
                "channel": [c for c, _ in parts], "filter": [f for _, f in parts],
                "chi2": stored_array(arrays, "ranking/chi2", kind="f", shape=(n,), owner=owner),
            })
        ex.n_channels_in_ = M
        ex.n_features_in_ = M
        ex.feature_names_in_ = np.asarray(channels.tolist(), dtype=object)
        ex.mean_ = mean
        ex.scale_ = scale
        ex.encoding_names_ = names
        ex.ranking_ = ranking
        ex.selected_names_ = selected
        ex.selected_indices_ = idx
        return ex
