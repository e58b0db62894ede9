"""Spike lists convert to the firing map G and to counts and rates (§IV-C.2-3)."""

from __future__ import annotations

import numpy as np
import pytest

from cttm.exceptions import DataError
from cttm.snn import RasterBatch, SpikeRaster


def test_firing_map_marks_exactly_the_spikes():
    raster = SpikeRaster(spikes=np.array([[0, 1], [3, 1], [9, 0]]), n_neurons=2, duration_ms=10)
    g = raster.to_firing_map()
    assert g.shape == (2, 10) and g.dtype == bool
    assert sorted(zip(*np.nonzero(g), strict=True)) == [(0, 9), (1, 0), (1, 3)]
    assert raster.counts().tolist() == [1, 2]
    np.testing.assert_allclose(raster.firing_rates(), [0.1, 0.2])
    assert raster.n_spikes == 3


def test_batch_splits_into_rasters_and_counts():
    spikes = np.array([[0, 1, 2], [0, 4, 0], [2, 0, 2], [2, 1, 2]])
    batch = RasterBatch(spikes=spikes, durations_ms=[5, 8, 4], n_neurons=3)
    assert len(batch) == 3
    assert batch[0].spikes.tolist() == [[1, 2], [4, 0]]
    assert batch[1].n_spikes == 0 and batch[1].duration_ms == 8
    assert batch[-1].counts().tolist() == [0, 0, 2]
    np.testing.assert_array_equal(batch.counts(), [[1, 0, 1], [0, 0, 0], [0, 0, 2]])
    np.testing.assert_allclose(batch.firing_rates()[2], [0, 0, 0.5])
    assert batch.event_index.tolist() == [0, 1, 2]
    with pytest.raises(IndexError):
        batch[3]


def test_rasters_reject_spikes_outside_the_map():
    with pytest.raises(DataError, match=r"t in \[0, 10\)"):
        SpikeRaster(spikes=np.array([[10, 0]]), n_neurons=2, duration_ms=10)
    with pytest.raises(DataError, match="below the duration"):
        RasterBatch(spikes=np.array([[0, 5, 0]]), durations_ms=[5], n_neurons=1)
    with pytest.raises(DataError, match=r"shape \(K, 3\)"):
        RasterBatch(spikes=np.zeros((2, 2), dtype=int), durations_ms=[5], n_neurons=1)
