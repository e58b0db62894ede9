"""cttm.features."""
