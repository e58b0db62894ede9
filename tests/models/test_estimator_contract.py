"""scikit-learn's data-independent estimator checks, on every estimator of cttm.models.

The data-dependent checks of `check_estimator` feed 2-D arrays; our estimators take ragged
sequences of (L_k, M) event matrices by design, so only the checks that inspect the
constructor and the parameter interface apply. The fitted behaviour (determinism, errors,
no leakage) is tested per estimator in its own test file.
"""

import pytest
from sklearn.utils.estimator_checks import (
    check_get_params_invariance,
    check_no_attributes_set_in_init,
    check_parameters_default_constructible,
    check_set_params,
)

from cttm.models import (
    CTTMClassifier,
    CTTMJointClassifier,
    CTTMPlusClassifier,
    DTWClassifier,
    IshiiClassifier,
    PrefixLogisticClassifier,
    SNNPNGClassifier,
)

ESTIMATORS = [CTTMClassifier(), CTTMPlusClassifier(), CTTMJointClassifier(), DTWClassifier(),
              IshiiClassifier(), SNNPNGClassifier(), PrefixLogisticClassifier()]
CHECKS = [check_no_attributes_set_in_init, check_parameters_default_constructible,
          check_get_params_invariance, check_set_params]


@pytest.mark.parametrize("estimator", ESTIMATORS, ids=lambda e: type(e).__name__)
@pytest.mark.parametrize("check", CHECKS, ids=lambda c: c.__name__)
def test_sklearn_interface_checks(estimator, check):
    check(type(estimator).__name__, estimator)
