"""Estimators (scikit-learn API): CTTM and the baselines of §V-C.

Each takes X as a sequence of (L_k, M) raw event matrices and y as 0/1 labels; subjects
travel as `groups`. Nothing here imports `cttm.data` (docs/architecture.md).
"""

from cttm.models._contract import EarlyPredictionMixin, FitPiece
from cttm.models.cttm import CTTMClassifier
from cttm.models.cttm_plus import CTTMPlusClassifier
from cttm.models.dtw import DTWClassifier, dtw_distance
from cttm.models.ishii import IshiiClassifier, ishii_features
from cttm.models.persist import load_model, save_model
from cttm.models.prefix_lr import PrefixLogisticClassifier, prefix_statistics
from cttm.models.snn_bank import SNNBank, fit_snn_front_end, train_snn_bank
from cttm.models.snn_png import SNNPNGClassifier
from cttm.models.snn_strings import SNNStringsClassifier
from cttm.models.svm import RBFSVMState, fit_rbf_svm

__all__ = [
    "CTTMClassifier",
    "CTTMPlusClassifier",
    "DTWClassifier",
    "EarlyPredictionMixin",
    "FitPiece",
    "IshiiClassifier",
    "PrefixLogisticClassifier",
    "RBFSVMState",
    "SNNBank",
    "SNNPNGClassifier",
    "SNNStringsClassifier",
    "dtw_distance",
    "fit_rbf_svm",
    "fit_snn_front_end",
    "ishii_features",
    "load_model",
    "prefix_statistics",
    "save_model",
    "train_snn_bank",
]
