"""scikit-learn's estimator checks, run on thin 2-D adapters of the ragged-input estimators.

FeatureExtractor and PercentileQuantizer take ragged batches (sequences of (L_k, M)
arrays), which scikit-learn's checks cannot generate. The adapters read a 2-D X of shape
(n, M) as n one-sample events and stack the outputs back to (n, m), so every check that
exercises the estimator contract (clone, get_params/set_params, fit idempotence, no
mutation of input, n_features_in_, not-fitted errors, NaN/inf/complex/empty input,
pickling, ...) runs against the real estimators. The raw estimators run only the checks
that do not feed them 2-D data. Every remaining exclusion is a strict xfail: a check that
starts to pass fails the test, so the list cannot go stale.
"""

from functools import partial

import numpy as np
import pytest
from sklearn.base import BaseEstimator, TransformerMixin, clone
from sklearn.utils.estimator_checks import estimator_checks_generator

from cttm.config import FeatureConfig
from cttm.encoding import PercentileQuantizer
from cttm.features import FeatureExtractor


def _as_2d_rows(X):
    """X as an array; real input as float64 (numpy's TypeError for objects), complex kept
    so that the wrapped estimator's own complex check is what answers."""
    X = np.asarray(X)
    return X if np.iscomplexobj(X) else X.astype(np.float64)


class _EventsAs2D(TransformerMixin, BaseEstimator):
    """Adapter: rows of a 2-D X are one-sample events of the wrapped ragged estimator."""

    def __init__(self, estimator=None):
        self.estimator = estimator

    def fit(self, X, y=None):
        X = _as_2d_rows(X)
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
        X = _as_2d_rows(X)
        if X.ndim != 2:
            raise ValueError(f"Expected 2D array, got {X.ndim}D array instead.")
        return np.vstack(self.estimator_.transform(list(X[:, None, :])))


# Checks that feed the raw estimators 2-D arrays, which they reject by design: not run
# on the raw estimators (the _EventsAs2D adapters run them instead).
RAW_SKIPPED = frozenset({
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
})

# Checks expected to fail on the adapters, and why (strict: they must fail).
SPARSE = "ragged dense events only; sparse input is not supported"
ADAPTER_EXCLUDED = {
    "check_estimator_sparse_tag": SPARSE,
    "check_estimator_sparse_array": SPARSE,
    "check_estimator_sparse_matrix": SPARSE,
    "check_fit2d_predict1d": (
        "a 1-D X stops at the adapter, which has no event to pass on; the estimators' "
        "own message for a 1-D event is tested in tests/foundation"),
}
QUANTIZER_EXCLUDED = {
    "check_transformer_preserve_dtypes": "the quantiser outputs int64 levels by design (§IV-B)",
}


def _expected_failures(estimator):
    if isinstance(estimator.estimator, PercentileQuantizer):
        return {**ADAPTER_EXCLUDED, **QUANTIZER_EXCLUDED}
    return ADAPTER_EXCLUDED


def _check_name(check):
    return check.func.__name__ if isinstance(check, partial) else check.__name__


def _case_id(estimator, check):
    inner = f"({type(estimator.estimator).__name__})" if isinstance(estimator, _EventsAs2D) \
        else ""
    keywords = check.keywords if isinstance(check, partial) else {}
    extra = ",".join(f"{k}={v}" for k, v in sorted(keywords.items()))
    return f"{type(estimator).__name__}{inner}-{_check_name(check)}" + (
        f"({extra})" if extra else "")


def _raw_estimators():
    return [FeatureExtractor(), PercentileQuantizer()]


def _adapters():
    fixed = FeatureConfig(fixed_features=("ch0_identity",))
    return [_EventsAs2D(FeatureExtractor(features=fixed)),
            _EventsAs2D(PercentileQuantizer(constant_feature="middle"))]


def _cases():
    for raw in _raw_estimators():
        for estimator, check in estimator_checks_generator(raw, legacy=True):
            if _check_name(check) not in RAW_SKIPPED:
                yield pytest.param(estimator, check, id=_case_id(estimator, check))
    for adapter in _adapters():
        excluded = _expected_failures(adapter)
        for estimator, check in estimator_checks_generator(adapter, legacy=True):
            name = _check_name(check)
            marks = [pytest.mark.xfail(reason=excluded[name], strict=True)] \
                if name in excluded else []
            yield pytest.param(estimator, check, marks=marks, id=_case_id(estimator, check))


CASES = list(_cases())


@pytest.mark.parametrize(("estimator", "check"), CASES)
def test_sklearn_estimator_checks(estimator, check):
    check(estimator)


def test_every_listed_check_exists():
    # A renamed or removed scikit-learn check must not leave a dead entry behind.
    names = {_check_name(check) for est in _raw_estimators() + _adapters()
             for _, check in estimator_checks_generator(est, legacy=True)}
    listed = RAW_SKIPPED | set(ADAPTER_EXCLUDED) | set(QUANTIZER_EXCLUDED)
    assert listed <= names, sorted(listed - names)
