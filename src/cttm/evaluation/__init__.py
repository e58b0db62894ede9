"""Early evaluation: τ truncation, F1 and earliness metrics, the LOSO runner, results files."""

from cttm.evaluation.loso import (
    EarlyEvaluation,
    EvaluationTask,
    FoldOutput,
    evaluate_early,
    evaluate_many,
    predict_all_taus,
)
from cttm.evaluation.metrics import (
    all_give_f1,
    choose_early_threshold,
    classification_metrics,
    early_decision_sweep,
    early_decisions,
    harmonic_mean_accuracy_earliness,
)
from cttm.evaluation.partial import prefix_lengths, truncate_events
from cttm.evaluation.results import build_results, read_results, strip_timing, write_results

__all__ = [
    "EarlyEvaluation",
    "EvaluationTask",
    "FoldOutput",
    "all_give_f1",
    "build_results",
    "choose_early_threshold",
    "classification_metrics",
    "early_decision_sweep",
    "early_decisions",
    "evaluate_early",
    "evaluate_many",
    "harmonic_mean_accuracy_earliness",
    "predict_all_taus",
    "prefix_lengths",
    "read_results",
    "strip_timing",
    "truncate_events",
    "write_results",
]
