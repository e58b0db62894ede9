"""cttm.models."""
