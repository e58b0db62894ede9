"""The 6-kernel filter bank (docs/methods.md §2): true convolution, edge padding, both alignments.

Expected values are worked out by hand from y[t] = Σ_j k[j]·x[t + c − j] (centred, c the
half-width) with x clamped to its first/last sample outside the signal.
"""

import numpy as np
import pytest

from cttm.config import FILTER_NAMES
from cttm.exceptions import ConfigError
from cttm.features import (
    FILTER_KERNELS,
    apply_filter,
    encoding_names,
    filter_bank,
    filter_reach,
    split_encoding_name,
)

G1 = [0.07076637, 0.2444604, 0.36954646, 0.2444604, 0.07076637]
G2 = [-0.30382074, 0.711625, -0.00138604, 0.82928317, -0.23570139]


def test_kernels_are_the_numbers_of_methods_md():
    assert tuple(FILTER_KERNELS) == FILTER_NAMES
    assert FILTER_KERNELS["identity"].tolist() == [1.0]
    assert FILTER_KERNELS["sobel"].tolist() == [-1.0, 0.0, 1.0]
    assert FILTER_KERNELS["canny"].tolist() == [-0.25, -0.5, 0.0, 0.5, 0.25]
    assert FILTER_KERNELS["log"].tolist() == [-0.25, 0.0, 0.5, 0.0, -0.25]
    assert FILTER_KERNELS["gabor1"].tolist() == G1
    assert FILTER_KERNELS["gabor2"].tolist() == G2


IMPULSE = np.array([0.0, 0, 0, 1, 0, 0, 0])


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("identity", [0, 0, 0, 1, 0, 0, 0]),
        ("sobel", [0, 0, -1, 0, 1, 0, 0]),
        ("canny", [0, -0.25, -0.5, 0, 0.5, 0.25, 0]),
        ("log", [0, -0.25, 0, 0.5, 0, -0.25, 0]),
        ("gabor1", [0, *G1, 0]),
        ("gabor2", [0, *G2, 0]),  # impulse response of a convolution = the kernel in order
    ],
)
def test_impulse_response(name, expected):
    np.testing.assert_allclose(apply_filter(IMPULSE, name), expected, rtol=0, atol=1e-15)


def test_impulse_at_the_edge_is_replicated_into_the_padding():
    x = np.array([1.0, 0, 0, 0, 0])  # padding on the left repeats the 1
    assert apply_filter(x, "sobel").tolist() == [1.0, 1.0, 0.0, 0.0, 0.0]
    assert apply_filter(x, "canny").tolist() == [0.75, 0.75, 0.25, 0.0, 0.0]
    assert apply_filter(x, "log").tolist() == [0.25, -0.25, -0.25, 0.0, 0.0]


def test_step_response_including_edges():
    x = np.array([0.0, 0, 0, 1, 1, 1])
    assert apply_filter(x, "identity").tolist() == x.tolist()
    assert apply_filter(x, "sobel").tolist() == [0, 0, -1, -1, 0, 0]
    assert apply_filter(x, "canny").tolist() == [0, -0.25, -0.75, -0.75, -0.25, 0]
    assert apply_filter(x, "log").tolist() == [0, -0.25, -0.25, 0.25, 0.25, 0]


def test_ramp_response_including_edges():
    x = np.arange(5.0)
    assert apply_filter(x, "sobel").tolist() == [-1, -2, -2, -2, -1]
    assert apply_filter(x, "canny").tolist() == [-1, -1.75, -2, -1.75, -1]
    assert apply_filter(x, "log").tolist() == [-0.5, -0.25, 0, 0.25, 0.5]
    # gabor2 is asymmetric, so this tells convolution from correlation (which gives 2.2539):
    # k0·4 + k1·3 + k2·2 + k3·1 + k4·0
    assert apply_filter(x, "gabor2")[2] == pytest.approx(1.74610313, abs=1e-8)


def test_constant_input_gives_kernel_sum():
    x = np.full((7, 2), 3.0)
    for name, k in FILTER_KERNELS.items():
        np.testing.assert_allclose(apply_filter(x, name), 3.0 * k.sum(), atol=1e-12)


@pytest.mark.parametrize("name", FILTER_NAMES)
def test_centred_matches_numpy_convolve_with_edge_padding(name):
    rng = np.random.default_rng(1)
    x = rng.normal(size=11)
    k = FILTER_KERNELS[name]
    c = (k.size - 1) // 2
    ref = np.convolve(np.pad(x, c, mode="edge"), k, mode="valid")
    np.testing.assert_allclose(apply_filter(x, name), ref, atol=1e-12)
    causal = np.convolve(np.pad(x, (2 * c, 0), mode="edge"), k, mode="valid")
    np.testing.assert_allclose(apply_filter(x, name, alignment="causal"), causal, atol=1e-12)


def test_causal_output_is_centred_output_shifted_by_half_width():
    x = np.array([1.5, 2.0, -1.0, 4.0, 3.0, 5.0, -2.0, 1.0])
    for name in ("canny", "gabor2"):
        causal = apply_filter(x, name, alignment="causal")
        centred = apply_filter(x, name)
        # causal[t] = Σ_j k[j]·x[t − j] = centred[t − 2]: the same kernel, 2 samples later.
        np.testing.assert_array_equal(causal[2:], centred[:-2])
        # Before that, both clamp to x[0]: causal[0] is the kernel sum times x[0].
        assert causal[0] == pytest.approx(FILTER_KERNELS[name].sum() * x[0])


def test_causal_output_uses_no_future_sample():
    rng = np.random.default_rng(2)
    x = rng.normal(size=12)
    for name in FILTER_NAMES:
        for t in range(12):
            changed = x.copy()
            changed[t + 1 :] = 1e6
            a = apply_filter(x, name, alignment="causal")[t]
            b = apply_filter(changed, name, alignment="causal")[t]
            assert a == b, (name, t)


def test_centred_prefix_is_not_a_truncation_of_the_full_encoding():
    # Documented consequence (docs/methods.md §2): the last 2 samples of a prefix differ.
    x = np.arange(10.0)
    full = apply_filter(x, "canny")
    prefix = apply_filter(x[:6], "canny")
    np.testing.assert_array_equal(prefix[:4], full[:4])
    assert not np.allclose(prefix[4:], full[4:6])


def test_filter_bank_columns_are_channel_major_and_named():
    x = np.column_stack([np.arange(5.0), np.arange(5.0) ** 2])
    out = filter_bank(x)
    names = encoding_names(["a", "b"])
    assert out.shape == (5, 12)
    assert names[7] == "b_sobel"
    np.testing.assert_array_equal(out[:, 7], apply_filter(x[:, 1], "sobel"))
    assert split_encoding_name("Epoc.gyro_y_identity") == ("Epoc.gyro_y", "identity")


def test_bad_filter_name_and_alignment_are_config_errors():
    with pytest.raises(ConfigError, match="Unknown filter 'sobol'"):
        apply_filter(np.zeros(3), "sobol")
    with pytest.raises(ConfigError, match="'alignment' parameter must be 'centred' or 'causal'"):
        apply_filter(np.zeros(3), "sobel", alignment="center")
    with pytest.raises(ConfigError, match="not of the form '<channel>_<filter>'"):
        split_encoding_name("Epoc.gyro_y")


@pytest.mark.parametrize("alignment", ["centred", "causal"])
@pytest.mark.parametrize("name", FILTER_NAMES)
def test_a_batch_of_windows_is_filtered_with_the_bits_of_one_call_each(name, alignment):
    rng = np.random.default_rng(3)
    windows = [rng.normal(size=(6, 4)) * 10.0 ** rng.integers(-3, 4) for _ in range(5)]
    batch = apply_filter(np.stack(windows, axis=1), name, alignment=alignment)
    for b, w in enumerate(windows):
        assert batch[:, b].tobytes() == apply_filter(w, name, alignment=alignment).tobytes()


def test_filter_reach_is_what_the_output_reads():
    assert filter_reach("identity") == (0, 0)
    assert filter_reach("sobel") == (1, 1)
    assert filter_reach("gabor2", alignment="causal") == (4, 0)
    with pytest.raises(ConfigError):
        filter_reach("nope")
