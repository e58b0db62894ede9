"""Leakage: a τ-prefix's encoding (features + levels) never depends on samples after its cut.

Property-tested with hypothesis over random events, τ and alterations, for both filter
alignments. Also pins down the branch point docs/methods.md §6 relies on: a prefix's encoding
agrees with the full event's on its first n_τ − 2 samples (centred) or n_τ (causal).
"""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cttm.config import FILTER_NAMES, FeatureConfig
from cttm.encoding import PercentileQuantizer
from cttm.features import FeatureExtractor, encoding_names

M = 3
ALL_ENCODINGS = tuple(encoding_names([f"ch{i}" for i in range(M)], FILTER_NAMES))


def _fit(alignment):
    rng = np.random.default_rng(0)
    X = [rng.normal(size=(int(rng.integers(3, 39)), M)) for _ in range(20)]
    y = np.array([0, 1] * 10)
    cfg = FeatureConfig(fixed_features=ALL_ENCODINGS, filter_alignment=alignment)
    fe = FeatureExtractor(features=cfg).fit(X, y)
    qz = PercentileQuantizer().fit(fe.transform(X))
    return fe, qz


PIPELINES = {a: _fit(a) for a in ("centred", "causal")}

finite = st.floats(-50, 50, allow_nan=False, allow_infinity=False)
event = st.integers(1, 39).flatmap(lambda n: arrays(np.float64, (n, M), elements=finite))


def _encode(alignment, x):
    fe, qz = PIPELINES[alignment]
    features = fe.transform([x])[0]
    return features, qz.transform([features])[0]


@settings(max_examples=60, deadline=None)
@given(
    x=event,
    tau=st.sampled_from([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]),
    noise=st.integers(0, 2**32 - 1),
    alignment=st.sampled_from(["centred", "causal"]),
)
def test_prefix_encoding_ignores_samples_after_the_cut(x, tau, noise, alignment):
    n = max(1, math.ceil(tau * x.shape[0]))
    altered = x.copy()
    altered[n:] = np.random.default_rng(noise).normal(scale=100, size=altered[n:].shape)
    f1, q1 = _encode(alignment, x[:n])
    f2, q2 = _encode(alignment, altered[:n])
    np.testing.assert_array_equal(f1, f2)
    np.testing.assert_array_equal(q1, q2)
    # The branch point: samples of the prefix that agree with the full event's encoding.
    full_f, full_q = _encode(alignment, x)
    shared = n if alignment == "causal" else max(0, n - 2)
    np.testing.assert_array_equal(f1[:shared], full_f[:shared])
    np.testing.assert_array_equal(q1[:shared], full_q[:shared])
    assert f1.shape == (n, len(ALL_ENCODINGS)) and q1.shape == f1.shape


def test_fitted_state_is_unchanged_by_other_subjects_at_transform_time():
    rng = np.random.default_rng(1)
    subject_a = [rng.normal(size=(12, M)) for _ in range(8)]
    subject_b = [rng.normal(loc=5.0, size=(12, M)) for _ in range(8)]
    y_a = np.array([0, 1] * 4)
    fe = FeatureExtractor(features=FeatureConfig(n_selected=4)).fit(subject_a, y_a)
    qz = PercentileQuantizer().fit(fe.transform(subject_a))
    before = (fe.mean_.copy(), fe.scale_.copy(), list(fe.selected_names_),
              qz.low_.copy(), qz.high_.copy())
    alone = qz.transform(fe.transform(subject_a))
    mixed = qz.transform(fe.transform(subject_b + subject_a))
    after = (fe.mean_, fe.scale_, fe.selected_names_, qz.low_, qz.high_)
    for b, a in zip(before, after, strict=True):
        np.testing.assert_array_equal(np.asarray(b), np.asarray(a))
    for got, want in zip(mixed[len(subject_b):], alone, strict=True):
        np.testing.assert_array_equal(got, want)


# -- transform_prefixes: every prefix at once, the same bits as one transform per prefix ---
taus_strategy = st.lists(st.floats(0.01, 1.0, allow_nan=False), min_size=1, max_size=6,
                         unique=True).map(sorted)


@settings(max_examples=60, deadline=None)
@given(events=st.lists(event, min_size=1, max_size=6), taus=taus_strategy,
       alignment=st.sampled_from(("centred", "causal")))
def test_transform_prefixes_equals_one_transform_per_prefix_bit_for_bit(events, taus,
                                                                        alignment):
    from cttm._prefix import truncate_events

    fe, _ = PIPELINES[alignment]
    together = fe.transform_prefixes(events, taus)
    assert len(together) == len(taus)
    for tau, per_event in zip(taus, together, strict=True):
        alone = fe.transform(truncate_events(events, tau))
        assert len(per_event) == len(events)
        for a, b in zip(alone, per_event, strict=True):
            assert a.shape == b.shape
            assert a.tobytes() == b.tobytes()


def test_transform_prefixes_re_filters_the_cut_from_the_prefix_alone():
    # A spike right after the cut must not reach the prefix's last rows (centred filters
    # read 2 samples ahead): the prefix's encoding is that of the event cut before it.
    fe, _ = PIPELINES["centred"]
    x = np.zeros((20, M))
    x[10:] = 40.0
    cut_event = x[:10].copy()
    (prefix,), = fe.transform_prefixes([x], [0.5])
    (alone,) = fe.transform([cut_event])
    assert prefix.tobytes() == alone.tobytes()
    (full,) = fe.transform([x])
    assert not np.array_equal(prefix, full[:10])  # the full event's rows 8, 9 see the step


def test_transform_prefixes_checks_its_taus():
    import pytest

    from cttm.exceptions import ConfigError

    fe, _ = PIPELINES["causal"]
    with pytest.raises(ConfigError, match="tau"):
        fe.transform_prefixes([np.zeros((5, M))], [1.5])
