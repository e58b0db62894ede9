"""Partial observations X_k^τ of ragged event batches (§III): the rule of `cttm._prefix`."""

from cttm._prefix import prefix_length, prefix_lengths, truncate_events

__all__ = ["prefix_length", "prefix_lengths", "truncate_events"]
