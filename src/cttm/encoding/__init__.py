"""cttm.encoding."""
