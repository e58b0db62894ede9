"""Nearest-template classification of spiking responses: what SNN-PNG and SNN-strings share.

Both read CTTM's own front end and STDP-trained networks (`fit_snn_front_end`, so with the
same seed the very same networks, §V-C), describe each network's response to a τ-prefix
by a per-response record (activated polychronous groups, or spike strings), and vote by
the templates nearest to it: `n_templates` seeded random training events per class whose
τ-prefixes, for every τ in `taus`, are encoded from their own samples only and described
at fit time. Similarity of a query and a template = Σ over the m networks of the
descriptor's similarity in [0, 1]; the class score s_c is the mean of the `n_neighbors`
largest similarities to templates of class c (1-NN by default); P(give) and the label
follow `TemplateVoteMixin`.

A subclass supplies the descriptor: `_describe(batch, i)` (the records of the responses of
network i, with ``take`` and ``to_arrays``), `_compare(queries, templates, i)` (their
similarity matrix), `_descriptor_from_arrays`, the prefix of its arrays in model files,
and optionally a per-network structure learned after STDP (`_fit_structure`,
`_structure_arrays`, `_restore_structure`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from cttm._parallel import resolve_n_jobs
from cttm._types import FloatArray
from cttm._validation import check_fitted, check_labels, check_positive_int
from cttm.config import CTTMConfig
from cttm.exceptions import ConfigError, DataError
from cttm.models._common import (
    TemplateVoteMixin,
    check_class_counts,
    check_raw_events,
    draw_templates,
    fitted_taus,
)
from cttm.models._contract import EarlyPredictionMixin, resolve_seed
from cttm.models.snn_bank import (
    SNNBank,
    fit_snn_front_end,
    prefix_levels,
    resolve_config,
    restore_snn_front_end,
)

__all__ = ["SpikingTemplateClassifier"]


class SpikingTemplateClassifier(TemplateVoteMixin, EarlyPredictionMixin):
    """Base of the spiking nearest-template methods (see the module docstring)."""

    _fitted_attributes = ("feature_extractor_", "quantizer_", "bank_",
                          "template_descriptors_", "taus_", "n_channels_in_")
    # model-file prefix of the template descriptors ("strings" → strings{t}_{i}/)
    _descriptor_key = "descriptors"

    # -- what a subclass supplies ------------------------------------------------------
    def _describe(self, batch: Any, i: int) -> Any:
        raise NotImplementedError  # pragma: no cover - every subclass defines it

    def _compare(self, queries: Any, templates: Any, i: int) -> FloatArray:
        raise NotImplementedError  # pragma: no cover - every subclass defines it

    @classmethod
    def _descriptor_from_arrays(cls, arrays: dict[str, np.ndarray]) -> Any:
        raise NotImplementedError  # pragma: no cover - every subclass defines it

    def _check_descriptor_params(self) -> None:
        """Validate the descriptor's own parameters (ConfigError)."""

    def _fit_structure(self, bank: SNNBank) -> None:
        """Learn what the descriptor needs from the trained networks (default: nothing)."""

    def _structure_arrays(self) -> dict[str, np.ndarray]:
        return {}

    def _restore_structure(self, arrays: dict[str, np.ndarray], bank: SNNBank) -> None:
        """Set what `_fit_structure` sets from stored arrays (DataError if they disagree)."""

    def _check_descriptor(self, record: Any, i: int, n_templates: int, tau: float,
                          bank: SNNBank) -> None:
        if len(record) != n_templates:
            raise DataError(f"The stored {self._descriptor_key} at τ = {tau:g}, network {i} "
                            f"do not match the {n_templates} templates.")

    # -- parameters --------------------------------------------------------------------
    def _config(self) -> CTTMConfig:
        return resolve_config(self.config)

    def _check_params(self) -> tuple[int, int]:
        n_templates = check_positive_int(self.n_templates, "n_templates")
        k = check_positive_int(self.n_neighbors, "n_neighbors")
        if k > n_templates:
            raise ConfigError(f"The 'n_neighbors' parameter ({k}) exceeds 'n_templates' "
                              f"({n_templates}); at most n_templates neighbours per class exist.")
        self._check_descriptor_params()
        resolve_n_jobs(self.n_jobs)  # the one n_jobs rule of the thread pools
        return n_templates, k

    # -- encoding ----------------------------------------------------------------------
    def describe(self, batch: Any, feature: int) -> Any:
        """The descriptor records of responses `batch` of network `feature` (one per
        response, in batch order): what templates and queries are compared by."""
        check_fitted(self, self._fitted_attributes)
        return self._describe(batch, feature)

    def _descriptors(self, events: list[np.ndarray], taus: np.ndarray) -> list[list[Any]]:
        """Descriptors of each τ-prefix of each event, each prefix encoded from its own
        samples; returns [τ][network] records with one entry per event, in event order."""
        levels = prefix_levels(self.feature_extractor_, self.quantizer_, events, taus)
        out: list[list[Any]] = [[] for _ in taus]
        for i in range(self.bank_.n_features):
            batch = self.bank_.responses(levels, i, n_jobs=self.n_jobs)
            records = self._describe(batch, i)
            # Responses come in the simulator's order; index them by (prefix, event).
            where = np.empty((taus.size, len(events)), dtype=np.int64)
            where[batch.prefix_index, batch.event_index] = np.arange(len(batch))
            for t in range(taus.size):
                out[t].append(records.take(where[t]))
        return out

    # -- fit ---------------------------------------------------------------------------
    def fit(self, X: Sequence[Any], y: Any, groups: Any = None) -> SpikingTemplateClassifier:
        """Train the networks, draw the templates and describe their prefixes at every τ.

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
        self._check_parameters()
        n_templates, k = self._check_params()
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
        self._fit_structure(bank)
        indices = draw_templates(labels, n_templates, seed)
        self.template_indices_ = indices
        self.template_labels_ = labels[indices]
        self.template_descriptors_ = self._descriptors([events[i] for i in indices], taus)
        self.taus_ = taus
        self._record_input(events, self.channel_names, self.sample_rate_hz)
        return self

    # -- predict -----------------------------------------------------------------------
    def similarities(self, X: Sequence[Any], tau: float | None = None) -> FloatArray:
        """S(q, t): summed similarity of each observed event with each template.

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
        check_fitted(self, self._fitted_attributes)
        events = check_raw_events(X, self.n_channels_in_)
        return self._similarities(self._descriptors(events, np.array([1.0]))[0],
                                  self._resolve_tau(tau))

    def _similarities(self, queries: list[Any], tau: float) -> FloatArray:
        """S(q, t) of query descriptors ([network] records) against the templates at τ."""
        t = int(np.flatnonzero(self.taus_ == tau)[0])
        total = np.zeros((len(queries[0]), self.template_indices_.size))
        for i, records in enumerate(queries):
            total += self._compare(records, self.template_descriptors_[t][i], i)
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
        _, k = self._check_params()
        out = np.zeros((S.shape[0], 2))
        for c in (0, 1):
            block = np.sort(S[:, self.template_labels_ == c], axis=1)[:, ::-1]
            out[:, c] = block[:, :k].mean(axis=1)
        return out

    def _fitted_taus(self) -> np.ndarray:
        check_fitted(self, self._fitted_attributes)
        return self.taus_

    def predict_with_proba_taus(self, X: Sequence[Any], taus: Sequence[float]) -> tuple[
            np.ndarray, np.ndarray]:
        """Labels and probabilities of every event's τ-prefix for every τ, in one pass.

        The contract's method (`EarlyPredictionMixin`), overridden only to encode and
        simulate all τ-prefixes of an event together (one transform and one trunk
        simulation per event, docs/methods.md §6); the result equals cutting each prefix
        and calling `predict_proba(X^τ, tau=τ)`.

        Returns
        -------
        labels : ndarray of shape (n_taus, n_events), int
        proba : ndarray of shape (n_taus, n_events, 2)
        """
        events = self._checked_events(X)
        taus_arr = self._checked_taus(taus)
        described = self._descriptors(events, taus_arr)
        votes = [self._vote(self._class_scores(self._similarities(described[t], float(tau))))
                 for t, tau in enumerate(taus_arr)]
        return np.stack([v[0] for v in votes]), np.stack([v[1] for v in votes])

    def _class_evidence(self, X: Sequence[Any], tau: float | None) -> FloatArray:
        # P(give) = s_give / (s_keep + s_give), decision = s_give − s_keep.
        return self.class_similarities(X, tau)

    # -- stored state (model files: cttm.models.persist) -------------------------------
    def model_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """(meta, arrays): front end, networks, learned structure, template descriptors."""
        from cttm.models._state import input_meta, prefixed

        check_fitted(self, self._fitted_attributes)
        arrays = {**prefixed("extractor/", self.feature_extractor_.to_arrays()),
                  **prefixed("quantizer/", self.quantizer_.to_arrays()),
                  **prefixed("bank/", self.bank_.to_arrays()),
                  **self._structure_arrays(),
                  "taus": np.asarray(self.taus_, dtype=np.float64),
                  "template_indices": np.asarray(self.template_indices_, dtype=np.int64),
                  "template_labels": np.asarray(self.template_labels_, dtype=np.int64)}
        for t, per_network in enumerate(self.template_descriptors_):
            for i, record in enumerate(per_network):
                arrays.update(prefixed(f"{self._descriptor_key}{t}_{i}/", record.to_arrays()))
        return input_meta(self), arrays

    @classmethod
    def from_model_state(cls, params: dict[str, Any], meta: dict[str, Any],
                         arrays: dict[str, np.ndarray]) -> SpikingTemplateClassifier:
        """A fitted model from `model_state` output and its parameters (DataError if the
        pieces disagree)."""
        from cttm._validation import stored_array
        from cttm.models._state import restore_inputs, stored_taus, sub_arrays

        model = cls(**params)
        _, k = model._check_params()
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
        model._restore_structure(arrays, bank)
        described = []
        for t in range(taus.size):
            row = []
            for i in range(m):
                record = cls._descriptor_from_arrays(
                    sub_arrays(arrays, f"{cls._descriptor_key}{t}_{i}/"))
                model._check_descriptor(record, i, n, float(taus[t]), bank)
                row.append(record)
            described.append(row)
        restore_inputs(model, meta, ex.n_channels_in_)
        model.feature_extractor_, model.quantizer_, model.bank_ = ex, qu, bank
        model.template_indices_ = indices
        model.template_labels_ = labels
        model.template_descriptors_ = described
        model.taus_ = taus
        model.classes_ = np.array([0, 1])
        return model
