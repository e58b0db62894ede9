"""cttm.evaluation."""
