"""cttm: early turn-taking prediction with the Cognitive Turn-taking Model (Zhou & Wachs).

The public surface is listed in ``__all__``. Heavy parts (numba-compiled simulator,
scikit-learn estimators) load on first use, so ``import cttm`` stays fast.

>>> import cttm
>>> cttm.CTTMClassifier.__name__
'CTTMClassifier'
"""


from cttm._lazy import lazy_attributes
from cttm._version import __version__
from cttm.config import CTTMConfig
from cttm.exceptions import (
    ConfigError,
    CTTMError,
    DataError,
    DatasetFormatError,
    ModelFileError,
    NotFittedError,
)

_LAZY = {
    "EventSet": "cttm.data.events",
    "Recording": "cttm.data.segment",
    "Annotations": "cttm.data.segment",
    "segment": "cttm.data.segment",
    "load_dataset": "cttm.data.tables",
    "save_dataset": "cttm.data.tables",
    "SimulatorConfig": "cttm.data.synthetic",
    "simulate": "cttm.data.synthetic",
    "FeatureExtractor": "cttm.features.extractor",
    "PercentileQuantizer": "cttm.encoding.quantize",
    "CTTMClassifier": "cttm.models.cttm",
    "CTTMPlusClassifier": "cttm.models.cttm_plus",
    "CTTMJointClassifier": "cttm.models.cttm_joint",
    "make_method": "cttm.models.registry",
    "method_names": "cttm.models.registry",
    "DTWClassifier": "cttm.models.dtw",
    "IshiiClassifier": "cttm.models.ishii",
    "SNNPNGClassifier": "cttm.models.snn_png",
    "SNNStringsClassifier": "cttm.models.snn_strings",
    "PrefixLogisticClassifier": "cttm.models.prefix_lr",
    "MiniRocketRidgeClassifier": "cttm.anchors.minirocket",
    "TEASERClassifier": "cttm.anchors.teaser",
    "NonMyopicClassifier": "cttm.anchors.nonmyopic",
    "StreamingPredictor": "cttm.stream.predictor",
    "StreamingSpec": "cttm.stream.predictor",
    "TriggerPolicy": "cttm.stream.predictor",
    "load_streaming_model": "cttm.stream.modelfile",
    "save_streaming_model": "cttm.stream.modelfile",
    "save_model": "cttm.models.persist",
    "load_model": "cttm.models.persist",
    "evaluate_early": "cttm.evaluation.loso",
    "run_experiment": "cttm.experiment",
}

__all__ = [
    "__version__",
    "CTTMConfig",
    "CTTMError",
    "ConfigError",
    "DataError",
    "DatasetFormatError",
    "ModelFileError",
    "NotFittedError",
    *sorted(_LAZY),
]


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY)
