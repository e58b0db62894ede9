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


def _rows(*chunks):
    return [c for c in chunks if len(c)]


def test_a_restart_whose_chunk_has_no_rows_flags_the_first_rows_after_it():
    """A 5 s common clock jump with 'b' 10 ms behind 'a': the push that restarts the grid
    emits no row yet. Before: its flag was lost with it, so the live loop never reset the
    predictor and a give came from a prefix spanning the jump."""
    g = _grid()
    t = np.arange(20) * 0.05
    g.push(1, t, np.ones((20, 1)))
    g.push(0, t, np.ones((20, 2)))
    a_later = 6.0 + np.arange(20) * 0.05
    b_later = a_later - 0.01
    g.push(1, b_later[:1], np.ones((1, 1)))  # 'a' is stale meanwhile: rows, no restart
    restart = g.push(0, a_later[:1], np.ones((1, 2)))
    assert g.n_restarts == 1 and len(restart) == 0
    chunks = [g.push(1, b_later[1:], np.ones((19, 1))),
              g.push(0, a_later[1:], np.ones((19, 2))), g.flush()]
    with_rows = _rows(*chunks)
    assert with_rows and with_rows[0].restarted
    assert [c.restarted for c in with_rows[1:]] == [False] * (len(with_rows) - 1)
    assert with_rows[0].times_s[0] >= 6.0 - 0.01


@pytest.mark.parametrize("first", [0, 1], ids=["a-first", "b-first"])
@pytest.mark.parametrize("pause_s", [600.0, 5.0])
def test_streams_out_of_phase_restart_after_a_common_pause_instead_of_filling_it(pause_s,
                                                                                 first):
    """'b' samples half a period after 'a'. Before: when 'b' delivered first after a
    common 600 s pause (or forward jump), the gap was filled row by row, 12 040 rows."""
    g = _grid()
    times = {0: np.arange(40) * 0.05, 1: np.arange(40) * 0.05 + 0.025}
    values = {0: np.ones((40, 2)), 1: np.ones((40, 1))}
    order = (first, 1 - first)
    # As the live loop pulls them: both streams delivered just now, so neither is stale.
    fresh = (False, False)
    for s in order:
        g.push(s, times[s], values[s], stale_ok=fresh)
    resume_s = 2.0 + pause_s
    chunks = [g.push(s, times[s] + resume_s, values[s], stale_ok=fresh) for s in order]
    chunks.append(g.flush(fresh))
    rows = np.concatenate([c.times_s for c in chunks])
    assert g.n_restarts == 1
    assert rows.size <= 41 and not np.any((rows > 2.0) & (rows < resume_s))
    assert np.concatenate([c.valid for c in chunks]).all()
    assert [c.restarted for c in _rows(*chunks)].count(True) == 1


def test_a_pause_inside_one_push_is_not_filled():
    """Both streams deliver a 600 s pause inside one chunk each: at most the rows before
    the pause, then a restart after it; nothing is filled across it."""
    g = _grid()
    t = np.concatenate([np.arange(40) * 0.05, 602.0 + np.arange(40) * 0.05])
    chunks = [g.push(1, t + 0.025, np.ones((80, 1))), g.push(0, t, np.ones((80, 2))),
              g.flush()]
    rows = np.concatenate([c.times_s for c in chunks])
    assert rows.size <= 80
    assert not np.any((rows > 2.0 + g.max_gap_s) & (rows < 602.0))
    restarted = [c for c in _rows(*chunks) if c.restarted]
    assert len(restarted) == 1 and restarted[0].times_s[0] >= 602.0


@pytest.mark.parametrize("jump_s", [10.0, 600.0])
def test_the_last_row_before_a_common_jump_does_not_depend_on_how_samples_are_chunked(
        jump_s):
    """Two aligned streams jump ahead together. Before: when the samples after the jump
    came in the same pull as the last ones before it, the last row before the jump was
    skipped (the restart was checked first), so the live loop lost a row and its
    prediction that the offline run of the same data has (seen in the soak run)."""
    t = np.concatenate([np.arange(40) * 0.05, 2.0 + jump_s + np.arange(40) * 0.05])
    v2, v1 = np.arange(160.0).reshape(80, 2), np.arange(80.0)[:, None]

    fresh = (False, False)  # as the live loop pulls them: both delivered just now

    def rows(split):
        g = _grid()
        chunks = []
        for part in ((slice(0, split), slice(split, 80)) if split else (slice(0, 80),)):
            chunks += [g.push(1, t[part], v1[part], stale_ok=fresh),
                       g.push(0, t[part], v2[part], stale_ok=fresh)]
        chunks.append(g.flush(fresh))
        assert g.n_restarts == 1
        return (np.concatenate([c.times_s for c in chunks]),
                np.vstack([c.values for c in chunks]))

    apart, together = rows(40), rows(0)
    np.testing.assert_array_equal(together[0], apart[0])
    np.testing.assert_array_equal(together[1], apart[1])
    assert together[0].size == 80 and together[0][39] == pytest.approx(1.95)


def test_streams_back_one_by_one_after_a_common_pause_get_no_rows_in_the_pause():
    """Both streams pause for 60 s and have been silent long enough to be stale; 'a'
    comes back a moment before 'b'. Before: the grid held the last samples into the pause
    (2 valid rows, whose samples were at most max_wait_s old, then invalid ones up to
    max_gap_s) before it restarted, and the live loop could predict on them; whether it
    did depended on whether a pull fell between the two streams' returns (seen in the
    soak run after the dropout of all streams)."""
    t = np.concatenate([np.arange(40) * 0.05, 62.0 + np.arange(40) * 0.05])
    v2, v1 = np.arange(160.0).reshape(80, 2), np.arange(80.0)[:, None]
    g = _grid()
    chunks = [g.push(0, t[:40], v2[:40], stale_ok=(False, False)),
              g.push(1, t[:40], v1[:40], stale_ok=(False, False)),
              # 'a' is back; both have been silent for long (stale_ok), 'b' not yet back
              g.push(0, t[40:], v2[40:], stale_ok=(True, True)),
              g.push(1, t[40:], v1[40:], stale_ok=(False, False)), g.flush((False, False))]
    rows = np.concatenate([c.times_s for c in chunks])
    assert not np.any((rows > 1.95 + 1e-9) & (rows < 62.0 - 1e-9)), rows[38:45]
    np.testing.assert_allclose(rows, t)
    assert np.concatenate([c.valid for c in chunks]).all() and g.n_restarts == 1


def test_a_stream_that_stops_for_good_keeps_the_grid_moving_with_bounded_memory():
    """'b' stops at 1 s and 'a' goes on for 10 minutes: every push of 'a' brings rows
    (invalid: 'b' is stale), the grid keeps max_gap_s of 'a' samples, not the whole
    outage; when 'b' is back (its first samples after 'a's of the same time) the rows are
    valid again, and every row equals what the grid makes of the same samples pushed at
    once."""
    ta = np.arange(0, 600, 0.05)
    tb = np.concatenate([np.arange(0, 1, 0.05), np.arange(600, 601, 0.05)])
    ta = np.concatenate([ta, np.arange(600, 601, 0.05)])
    va = np.column_stack([np.sin(ta), np.cos(ta)])
    vb = np.arange(tb.size, dtype=float)[:, None]
    g = _grid()
    chunks = [g.push(0, ta[:20], va[:20]), g.push(1, tb[:20], vb[:20])]
    kept = []
    for i in range(20, 12000, 10):  # then 'a' alone, in 0.5 s chunks
        chunks.append(g.push(0, ta[i:i + 10], va[i:i + 10]))
        kept.append(g._times[0].size)
        if i >= 100:  # past the first seconds the outage's rows come as it goes
            assert 9 <= len(chunks[-1]) <= 11, (i, len(chunks[-1]))
    assert max(kept) <= 2.0 * 20 + 11  # max_gap_s of 'a' and one chunk
    chunks += [g.push(0, ta[12000:], va[12000:]), g.push(1, tb[20:], vb[20:])]
    live = _joined(chunks)
    ref = _grid()
    once = _joined([ref.push(1, tb, vb), ref.push(0, ta, va)])
    np.testing.assert_array_equal(live[0], once[0])
    np.testing.assert_array_equal(live[1], once[1])
    np.testing.assert_array_equal(live[2], once[2])
    outage = (live[0] > 1.3) & (live[0] < 599.9)
    assert outage.sum() > 11900 and not live[2][outage].any()
    assert live[2][-5:].all() and g.n_restarts == 0


def test_a_dead_stream_does_not_hold_back_a_restart_of_the_others():
    """'b' stops for good at 1 s; 'a' pauses from 30 s to 90 s: the grid restarts at 90 s
    (with 'b' still dead, its rows are invalid) instead of waiting for 'b' forever."""
    ta = np.concatenate([np.arange(0, 30, 0.05), np.arange(90, 100, 0.05)])
    va = np.ones((ta.size, 2))
    g = _grid()
    g.push(1, np.arange(0, 1, 0.05), np.ones((20, 1)))
    first = g.push(0, ta[ta < 30], va[ta < 30])
    tail = g.push(0, ta[ta >= 90], va[ta >= 90])  # the rows up to the pause come first
    after = g.flush()
    # rows trail the live stream by max_gap_s while the other is dead
    assert first.times_s[-1] == pytest.approx(27.95) and tail.times_s[-1] == pytest.approx(29.95)
    assert after.restarted and g.n_restarts == 1
    assert after.times_s[0] == pytest.approx(90.0) and len(after) == pytest.approx(160, abs=2)
    assert not after.valid.any()


def _joined(chunks):
    return (np.concatenate([c.times_s for c in chunks]),
            np.concatenate([c.values for c in chunks]),
            np.concatenate([c.valid for c in chunks]))
