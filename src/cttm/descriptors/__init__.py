"""Descriptors of spiking responses: the NHNF histogram (§IV-C.3) and spike strings."""

from cttm.descriptors.nhnf import bin_edges, concatenate_descriptors, nhnf, nhnf_from_counts

__all__ = ["bin_edges", "concatenate_descriptors", "nhnf", "nhnf_from_counts"]
