"""Features (§V-B): EWMA smoothing, z-score, the 6-filter bank and χ² selection.

`FeatureExtractor` chains them as a scikit-learn transformer on ragged batches of event
matrices (sequences of (L_k, M) arrays); the functions are the pure building blocks.
"""

from cttm.features.extractor import FeatureExtractor
from cttm.features.filterbank import (
    FILTER_KERNELS,
    FILTER_NAMES,
    apply_filter,
    encoding_name,
    encoding_names,
    filter_bank,
    filter_reach,
    split_encoding_name,
)
from cttm.features.selection import (
    PAPER_TABLE_I_CHI2,
    PAPER_TABLE_I_FEATURES,
    binarize_median,
    binarize_two_means,
    chi2_scores,
    chi2_statistic,
    rank_encodings,
)
from cttm.features.smoothing import ewma, fit_standardizer, standardize

__all__ = [
    "FeatureExtractor",
    "FILTER_KERNELS",
    "FILTER_NAMES",
    "PAPER_TABLE_I_CHI2",
    "PAPER_TABLE_I_FEATURES",
    "apply_filter",
    "binarize_median",
    "binarize_two_means",
    "chi2_scores",
    "chi2_statistic",
    "encoding_name",
    "encoding_names",
    "ewma",
    "filter_bank",
    "filter_reach",
    "fit_standardizer",
    "rank_encodings",
    "split_encoding_name",
    "standardize",
]
