"""Descriptors of spiking responses: the NHNF histogram (§IV-C.3), activated polychronous groups
(SNN-PNG) and spike strings (SNN-strings)."""

from cttm.descriptors.nhnf import bin_edges, concatenate_descriptors, nhnf, nhnf_from_counts
from cttm.descriptors.spike_strings import (
    DEFAULT_JACCARD_THRESHOLD,
    SpikeStrings,
    similarity_matrix,
    spike_strings,
    string_similarity,
    strings_from_sets,
    weighted_lcs,
)

__all__ = [
    "DEFAULT_JACCARD_THRESHOLD",
    "SpikeStrings",
    "bin_edges",
    "concatenate_descriptors",
    "nhnf",
    "nhnf_from_counts",
    "similarity_matrix",
    "spike_strings",
    "string_similarity",
    "strings_from_sets",
    "weighted_lcs",
]
