"""The live sample grid: causal sample-and-hold as the XDF reader, and its fault handling."""

import numpy as np
import pytest

from cttm.data.xdf import sample_and_hold
from cttm.exceptions import DataError
from cttm.stream.grid import SampleGrid, match_channels


def _grid(names=(("a.x", "a.y"), ("b.z",)), model=("b.z", "a.x", "a.y"), **kw):
    cols = match_channels(model, names)
    return SampleGrid(cols, len(model), 20.0, names=["a", "b"], **kw)


def test_missing_channel_is_named_before_start():
    with pytest.raises(DataError, match=r"'c\.w'.*--stream"):
        match_channels(["a.x", "c.w"], [("a.x",)])


def test_two_streams_at_different_rates_follow_the_xdf_rule():
    g = _grid()
    ta = np.arange(0, 2, 0.01) + 0.003  # 100 Hz
    tb = np.arange(0, 2, 0.05) + 0.02   # 20 Hz, later start: the grid starts there
    va = np.column_stack([np.sin(ta), np.cos(ta)])
    vb = np.arange(tb.size, dtype=float)[:, None]
    out_t, out_v = [], []
    for i in range(0, ta.size, 7):  # chunks of unequal size, interleaved
        for c in (g.push(0, ta[i:i + 7], va[i:i + 7]),
                  g.push(1, tb[i // 5:(i + 7) // 5], vb[i // 5:(i + 7) // 5])):
            assert c.valid.all()
            out_t.append(c.times_s)
            out_v.append(c.values)
    times = np.concatenate(out_t)
    values = np.vstack(out_v)
    expected_grid = tb[0] + np.arange(times.size) / 20.0
    np.testing.assert_array_equal(times, expected_grid)
    np.testing.assert_array_equal(values[:, 0], sample_and_hold(tb, vb, times)[:, 0])
    np.testing.assert_array_equal(values[:, 1:], sample_and_hold(ta, va, times))


def test_a_stream_that_stops_gives_invalid_rows_and_recovers():
    g = _grid()
    t = np.arange(0, 3, 0.05)
    v2, v1 = np.ones((t.size, 2)), np.ones((t.size, 1))
    g.push(0, t[:20], v2[:20])
    g.push(1, t[:20], v1[:20])
    # b stops for 1 s while a goes on: rows are emitted (a runs ahead); those holding a
    # b sample older than max_wait_s (0.25 s) are invalid.
    c = g.push(0, t[20:40], v2[20:40])
    age = c.times_s - t[19]
    assert len(c) > 0
    assert c.valid.tolist() == (age <= 0.25 + 1e-9).tolist() and not c.valid[-1]
    assert any("'b' is stale" in n for n in c.notes)
    # b comes back: rows from then on are valid again.
    g.push(1, t[40:60], v1[40:60])
    c = g.push(0, t[40:60], v2[40:60])
    assert c.valid[-5:].all()
    assert g.n_stale_rows > 0


def test_nan_and_inf_rows_are_invalid_not_dropped():
    g = _grid()
    t = np.arange(10) * 0.05
    a = np.ones((10, 2))
    a[3, 0] = np.nan
    a[6, 1] = np.inf
    g.push(1, t, np.ones((10, 1)))
    c = g.push(0, t, a)
    assert c.times_s.size == 10
    assert c.valid.tolist() == [i not in (3, 6) for i in range(10)]
    assert g.n_nonfinite[0] == 2


def test_clock_going_back_drops_those_samples_and_a_common_jump_restarts_the_grid():
    g = _grid()
    t = np.arange(10) * 0.05
    g.push(1, t, np.ones((10, 1)))
    g.push(0, t, np.ones((10, 2)))
    c = g.push(0, t[:3], np.ones((3, 2)))  # went back
    assert g.n_dropped[0] == 3 and any("clock went back" in n for n in c.notes)
    later = 100.0 + np.arange(10) * 0.05
    g.push(1, later, np.ones((10, 1)))
    c = g.push(0, later, np.ones((10, 2)))
    # Nothing is filled over the 100 s gap; the grid goes on at the new time, valid.
    assert g.n_restarts == 1
    assert c.times_s[-1] == pytest.approx(later[-1]) and c.valid[-5:].all()
    assert c.times_s.size <= 10


def test_a_stream_whose_clock_is_reset_far_back_restarts_the_grid():
    g = _grid()
    t = 50.0 + np.arange(10) * 0.05
    g.push(1, t, np.ones((10, 1)))
    g.push(0, t, np.ones((10, 2)))
    back = np.arange(10) * 0.05
    c1 = g.push(1, back, np.ones((10, 1)))
    c2 = g.push(0, back, np.ones((10, 2)))
    assert g.n_clock_resets == [1, 1] and g.n_dropped == [0, 0]
    assert g.n_restarts == 1
    rows = np.concatenate([c1.times_s, c2.times_s])
    assert rows.size and rows.max() < 1.0
