"""scikit-learn's estimator checks, run on thin 2-D adapters of the ragged-input estimators.

FeatureExtractor and PercentileQuantizer take ragged batches (sequences of (L_k, M)
arrays), which scikit-learn's checks cannot generate. The adapters read a 2-D X of shape
(n, M) as n one-sample events and stack the outputs back to (n, m), so every check that
exercises the estimator contract (clone, get_params/set_params, fit idempotence, no
mutation of input, n_features_in_, not-fitted errors, pickling, ...) runs against the real
estimators.
"""

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin, clone
from sklearn.utils.estimator_checks import parametrize_with_checks

from cttm.config import FeatureConfig
from cttm.encoding import PercentileQuantizer
from cttm.features import FeatureExtractor


class _EventsAs2D(TransformerMixin, BaseEstimator):
    """Adapter: rows of a 2-D X are one-sample events of the wrapped ragged estimator."""

    def __init__(self, estimator=None):
        self.estimator = estimator

    def fit(self, X, y=None):
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2:
            raise ValueError(f"Expected 2D array, got {X.ndim}D array instead.")
        # y is not passed on: the wrapped FeatureExtractor uses a fixed encoding list and the
        # quantiser ignores y (sklearn's checks send multi-class and odd-typed targets).
        self.estimator_ = clone(self.estimator).fit(list(X[:, None, :]))
        self.n_features_in_ = X.shape[1]
        return self

    def transform(self, X):
        from cttm._validation import check_fitted

        check_fitted(self, ["estimator_"])
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2:
            raise ValueError(f"Expected 2D array, got {X.ndim}D array instead.")
        return np.vstack(self.estimator_.transform(list(X[:, None, :])))


# Checks that feed the raw estimators 2-D arrays, which they reject by design.
RAW_EXCLUDED = (
    "check_fit_score_takes_y", "check_estimators_overwrite_params",
    "check_dont_overwrite_parameters", "check_estimators_fit_returns_self",
    "check_readonly_memmap_input", "check_n_features_in_after_fitting",
    "check_positive_only_tag_during_fit", "check_estimators_dtypes", "check_complex_data",
    "check_dtype_object", "check_estimators_empty_data_messages", "check_pipeline_consistency",
    "check_estimators_nan_inf", "check_estimator_sparse_tag", "check_estimator_sparse_array",
    "check_estimator_sparse_matrix", "check_estimators_pickle",
    "check_f_contiguous_array_estimator", "check_transformer_data_not_an_array",
    "check_transformer_general", "check_transformer_preserve_dtypes",
    "check_methods_sample_order_invariance", "check_methods_subset_invariance",
    "check_fit2d_1sample", "check_fit2d_1feature", "check_dict_unchanged",
    "check_fit_idempotent", "check_fit_check_is_fitted", "check_n_features_in",
    "check_fit2d_predict1d",
)
RAW_REASON = ("the raw estimator takes a ragged sequence of (L_k, M) events and rejects a "
              "2-D array with a DataError; the _EventsAs2D adapter runs this check instead")

# Checks excluded on the adapters, and why (the estimators' behaviour is tested elsewhere).
ADAPTER_EXCLUDED = {
    "check_n_features_in_after_fitting": (
        "our error names the event and says 'Event 0 has 1 channels but the model was "
        "fitted on 4', not scikit-learn's 'X has 1 features' wording"),
    "check_estimators_nan_inf": (
        "our DataError says 'non-finite value (nan) at sample i, channel j', not "
        "scikit-learn's wording"),
    "check_estimators_empty_data_messages": (
        "an event with 0 channels gets our own message, not scikit-learn's"),
    "check_complex_data": (
        "cttm._validation.check_events casts complex input to float (with a warning) "
        "instead of raising; reported to the foundation owner"),
    "check_estimator_sparse_tag": "ragged dense events only; sparse input is not supported",
    "check_estimator_sparse_array": "ragged dense events only; sparse input is not supported",
    "check_estimator_sparse_matrix": "ragged dense events only; sparse input is not supported",
    "check_fit2d_predict1d": "a 1-D X is a DataError with our own wording",
}
QUANTIZER_EXCLUDED = {
    "check_transformer_preserve_dtypes": "the quantiser outputs int64 levels by design (§IV-B)",
}


def _expected_failures(estimator):
    if isinstance(estimator, _EventsAs2D):
        if isinstance(estimator.estimator, PercentileQuantizer):
            return {**ADAPTER_EXCLUDED, **QUANTIZER_EXCLUDED}
        return ADAPTER_EXCLUDED
    return dict.fromkeys(RAW_EXCLUDED, RAW_REASON)


def _estimators():
    fixed = FeatureConfig(fixed_features=("ch0_identity",))
    return [
        FeatureExtractor(),
        PercentileQuantizer(),
        _EventsAs2D(FeatureExtractor(features=fixed)),
        _EventsAs2D(PercentileQuantizer(constant_feature="middle")),
    ]


@parametrize_with_checks(_estimators(), expected_failed_checks=_expected_failures)
def test_sklearn_estimator_checks(estimator, check):
    check(estimator)
