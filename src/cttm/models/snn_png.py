"""SNN-PNG, the paper's third benchmark (§V-C; Rekabdar et al. 2017): groups as features.

"SNN-PNG is a template-based technique and uses PNG as features": the same front end and
STDP-trained networks as CTTM (`fit_snn_front_end`, same config and `random_state`, hence
the very same networks); after training, the polychronous neuronal groups of each network
are found by Izhikevich's anchor search (`cttm.snn.polychrony`); each network's response
to a presentation becomes the sequence of groups it activates
(`cttm.descriptors.group_sequences`), and a query is compared with 20 templates per class
by the Jaccard similarity of the activated sets and the LCS of the activation sequences,
summed over the m networks (the per-feature networks fused as CTTM fuses them: one score
over all); the nearest template's class wins (1-NN).

Templates and τ as in every template method here: `n_templates` seeded random training
events per class, each τ-prefix encoded from its own samples only and described at fit
time, so a prefix observed at τ is compared with the templates' prefixes at the same τ.
docs/methods.md §8 lists the parameters, their sources and what the papers leave open.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

from cttm._types import FloatArray
from cttm.config import PAPER_TAUS, CTTMConfig, PolychronyConfig
from cttm.descriptors.group_sequences import (
    GroupSequences,
    activated_groups,
    group_similarity_matrix,
)
from cttm.exceptions import ConfigError, DataError
from cttm.models._constraints import Constraint, constraints
from cttm.models._spiking_templates import SpikingTemplateClassifier
from cttm.snn.polychrony import PolychronousGroups, find_groups

__all__ = ["SNNPNGClassifier"]


class SNNPNGClassifier(SpikingTemplateClassifier, ClassifierMixin, BaseEstimator):
    """SNN-PNG: nearest templates by the polychronous groups their responses activate.

    Decision rule: with S(q, t) = Σ_i sim_i(q, t) over the m networks, sim_i =
    (Jaccard of the activated group sets + LCS of the activation sequences / longer
    length) / 2 in [0, 1], the score of class c is s_c = mean of the `n_neighbors` largest
    S(q, t) over templates t of class c; predict argmax_c s_c, exact ties → 0 (keep).

    Parameters
    ----------
    config : CTTMConfig, optional
        Front-end and network settings, shared with CTTM (default: the paper's).
    taus : sequence of float
        Observation fractions τ at which the templates are described (§V-C: 0.1, …, 1.0);
        `predict(X, tau=τ)` needs τ among them (None means 1.0).
    n_templates : int, default 20
        Templates per class (§V-C: 20); all events of a class when it has fewer.
    n_neighbors : int, default 1
        Number of most similar templates per class averaged in the rule above (1: 1-NN).
    polychrony : PolychronyConfig, optional
        Group search and activation criteria (default: `PolychronyConfig()`, docs/methods.md
        §8 gives each value's source).
    channel_names : sequence of str, optional
        Names of the M raw channels, recorded so predictions can match data by name.
    sample_rate_hz : float, optional
        Rate of the training data, recorded so data at another rate are refused.
    random_state : int or None, default None
        Seed of the networks (as CTTM's) and of the template draw (None: fresh entropy).
    n_jobs : int, default 1
        Threads for STDP, the group search, responses and matching (−1: all cores).

    Attributes
    ----------
    feature_extractor_, quantizer_ : fitted front end (training events only)
    bank_ : SNNBank
        The m STDP-trained networks.
    groups_ : list of PolychronousGroups
        The groups of each network, found after training.
    classes_ : ndarray of shape (2,)
    n_channels_in_ : int
    taus_ : ndarray of shape (n_taus,)
    template_indices_, template_labels_ : ndarray of int, shape (n_templates_total,)
    template_descriptors_ : list over τ of list over networks of GroupSequences
        The activated groups of every template's prefix at ``taus_[t]`` in network i.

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

    _fitted_attributes = SpikingTemplateClassifier._fitted_attributes + ("groups_",)
    _descriptor_key = "activations"

    _parameter_constraints: ClassVar[dict[str, Constraint]] = constraints(
        "config", "taus", "n_templates", "n_neighbors", "polychrony", "channel_names",
        "sample_rate_hz", "random_state", "n_jobs")

    def __init__(
        self,
        config: CTTMConfig | None = None,
        *,
        taus: Sequence[float] = PAPER_TAUS,
        n_templates: int = 20,
        n_neighbors: int = 1,
        polychrony: PolychronyConfig | None = None,
        channel_names: Sequence[str] | None = None,
        sample_rate_hz: float | None = None,
        random_state: int | None = None,
        n_jobs: int = 1,
    ) -> None:
        self.config = config
        self.taus = taus
        self.n_templates = n_templates
        self.n_neighbors = n_neighbors
        self.polychrony = polychrony
        self.channel_names = channel_names
        self.sample_rate_hz = sample_rate_hz
        self.random_state = random_state
        self.n_jobs = n_jobs

    def _polychrony(self) -> PolychronyConfig:
        cfg = self.polychrony if self.polychrony is not None else PolychronyConfig()
        if not isinstance(cfg, PolychronyConfig):
            raise ConfigError("The 'polychrony' parameter must be a PolychronyConfig or None. "
                              f"Got {type(cfg).__name__}.")
        return cfg

    def _check_descriptor_params(self) -> None:
        self._polychrony()

    # -- the descriptor ----------------------------------------------------------------
    def _fit_structure(self, bank: Any) -> None:
        cfg = self._polychrony()
        self.groups_ = [find_groups(net, cfg, n_jobs=self.n_jobs) for net in bank.networks]

    def _describe(self, batch: Any, i: int) -> GroupSequences:
        cfg = self._polychrony()
        return activated_groups(batch, self.groups_[i], jitter_ms=cfg.jitter_ms,
                                min_activation=cfg.min_activation, n_jobs=self.n_jobs)

    def _compare(self, queries: GroupSequences, templates: GroupSequences,
                 i: int) -> FloatArray:
        return group_similarity_matrix(queries, templates, n_jobs=self.n_jobs)

    @classmethod
    def _descriptor_from_arrays(cls, arrays: dict[str, np.ndarray]) -> GroupSequences:
        return GroupSequences.from_arrays(arrays)

    def _check_descriptor(self, record: GroupSequences, i: int, n_templates: int,
                          tau: float, bank: Any) -> None:
        if len(record) != n_templates or record.n_groups != len(self.groups_[i]):
            raise DataError(f"The stored activated groups at τ = {tau:g}, network {i} do not "
                            f"match the {n_templates} templates and the network's "
                            f"{len(self.groups_[i])} groups.")

    def _structure_arrays(self) -> dict[str, np.ndarray]:
        from cttm.models._state import prefixed

        out: dict[str, np.ndarray] = {}
        for i, groups in enumerate(self.groups_):
            out.update(prefixed(f"groups{i}/", groups.to_arrays()))
        return out

    def _restore_structure(self, arrays: dict[str, np.ndarray], bank: Any) -> None:
        from cttm.models._state import sub_arrays

        restored = []
        for i, net in enumerate(bank.networks):
            groups = PolychronousGroups.from_arrays(sub_arrays(arrays, f"groups{i}/"))
            if groups.n_neurons != net.n_neurons:
                raise DataError(f"The stored groups of network {i} are for "
                                f"{groups.n_neurons} neurons; the network has {net.n_neurons}.")
            restored.append(groups)
        self.groups_ = restored

    @property
    def n_groups_(self) -> list[int]:
        """Number of polychronous groups found in each network."""
        return [len(g) for g in self.groups_]
