"""cttm.descriptors."""
