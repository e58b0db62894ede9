"""cttm.data."""
