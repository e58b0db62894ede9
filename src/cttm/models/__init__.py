"""Estimators (scikit-learn API): CTTM and the baselines of §V-C.

Each takes X as a sequence of (L_k, M) raw event matrices and y as 0/1 labels; subjects
travel as `groups`. Nothing here imports `cttm.data` (docs/architecture.md).

The names below are imported when first used, so that importing one light module of the
package (`cttm.models.registry`, which the command line reads for its help texts) does
not compile every estimator.
"""

from __future__ import annotations

from cttm._lazy import lazy_attributes

_LAZY = {
    "CTTMClassifier": "cttm.models.cttm",
    "CTTMPlusClassifier": "cttm.models.cttm_plus",
    "CTTMJointClassifier": "cttm.models.cttm_joint",
    "DTWClassifier": "cttm.models.dtw",
    "EarlyPredictionMixin": "cttm.models._contract",
    "FitPiece": "cttm.models._contract",
    "IshiiClassifier": "cttm.models.ishii",
    "MethodInfo": "cttm.models.registry",
    "PrefixLogisticClassifier": "cttm.models.prefix_lr",
    "RBFSVMState": "cttm.models.svm",
    "SNNBank": "cttm.models.snn_bank",
    "SNNPNGClassifier": "cttm.models.snn_png",
    "SNNStringsClassifier": "cttm.models.snn_strings",
    "dtw_distance": "cttm.models.dtw",
    "fit_rbf_svm": "cttm.models.svm",
    "fit_snn_front_end": "cttm.models.snn_bank",
    "ishii_features": "cttm.models.ishii",
    "load_model": "cttm.models.persist",
    "make_method": "cttm.models.registry",
    "method_names": "cttm.models.registry",
    "prefix_statistics": "cttm.models.prefix_lr",
    "save_model": "cttm.models.persist",
    "train_snn_bank": "cttm.models.snn_bank",
}

__all__ = sorted(_LAZY)


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY)
