"""cttm.stream."""
