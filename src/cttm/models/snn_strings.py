"""SNN-strings: template matching of spike strings, an ablation of SNN-PNG (docs/methods.md §8).

Not the paper's SNN-PNG benchmark (that one matches polychronous groups:
`cttm.models.snn_png`): this variant keeps its template matching (Jaccard and LCS, after
Rekabdar et al. 2017) but reads each response as raw spike strings instead of groups.

The same front end and STDP-trained networks as CTTM — FeatureExtractor →
PercentileQuantizer → one network per selected feature, built by `train_snn_bank` with the
same config and `random_state`, hence the very same networks — but the response of each
network is read as a spike string (one character per ms with firing: the set of neurons
firing then) and compared with templates by the Jaccard-weighted LCS of
`cttm.descriptors.spike_strings`. Templates are `n_templates` seeded random training events
per class. At fit time every template's τ-prefix, for every τ in `taus`, is encoded from its
own samples only and its strings stored, so a test prefix observed at τ is compared with the
templates' prefixes at the same τ. Similarity of a query and a template = Σ over the m
networks of the normalised weighted LCS of their strings; the class score is the mean of the
`n_neighbors` highest similarities to templates of that class (1-NN by default).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

from cttm._types import FloatArray
from cttm._validation import check_fraction
from cttm.config import PAPER_TAUS, CTTMConfig
from cttm.descriptors.spike_strings import SpikeStrings, similarity_matrix, spike_strings
from cttm.exceptions import DataError
from cttm.models._constraints import Constraint, constraints, number_in
from cttm.models._spiking_templates import SpikingTemplateClassifier

__all__ = ["SNNStringsClassifier"]


class SNNStringsClassifier(SpikingTemplateClassifier, ClassifierMixin, BaseEstimator):
    """SNN-strings variant: nearest templates by Jaccard-weighted LCS of spike strings.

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
    >>> clf = SNNStringsClassifier(cfg, taus=(0.5, 1.0), n_templates=3).fit(X, y)
    >>> clf.predict_proba([x[:5] for x in X[:2]], tau=0.5).shape
    (2, 2)
    """

    _parameter_constraints: ClassVar[dict[str, Constraint]] = constraints(
        "config", "taus", "n_templates", "n_neighbors", "channel_names", "sample_rate_hz",
        "random_state", "n_jobs", jaccard_threshold=number_in(0.0, 1.0))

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

    _descriptor_key = "strings"

    def _check_descriptor_params(self) -> None:
        check_fraction(self.jaccard_threshold, "jaccard_threshold")

    def _describe(self, batch: Any, i: int) -> SpikeStrings:
        return spike_strings(batch.spikes, len(batch), batch.n_neurons)

    def _compare(self, queries: SpikeStrings, templates: SpikeStrings, i: int) -> FloatArray:
        theta = check_fraction(self.jaccard_threshold, "jaccard_threshold")
        return similarity_matrix(queries, templates, theta, n_jobs=self.n_jobs)

    @classmethod
    def _descriptor_from_arrays(cls, arrays: dict[str, np.ndarray]) -> SpikeStrings:
        return SpikeStrings.from_arrays(arrays)

    def _check_descriptor(self, record: SpikeStrings, i: int, n_templates: int,
                          tau: float, bank: Any) -> None:
        if len(record) != n_templates or record.n_neurons != bank.networks[i].n_neurons:
            raise DataError(f"The stored spike strings at τ = {tau:g}, network "
                            f"{i} do not match the {n_templates} templates and the network.")

    @property
    def template_strings_(self) -> list[list[SpikeStrings]]:
        """``template_strings_[t][i]``: network i's strings of every template at ``taus_[t]``."""
        return self.template_descriptors_
