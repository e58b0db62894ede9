"""cttm.snn."""
