"""Firing maps can be drawn, one event or a 6 keep / 6 give grid (paper Fig. 7)."""

from __future__ import annotations

import numpy as np
import pytest

from cttm.exceptions import DataError
from cttm.plots import plot_firing_map, plot_firing_maps_grid
from cttm.snn import SpikeRaster


def _raster(seed: int) -> SpikeRaster:
    rng = np.random.default_rng(seed)
    spikes = np.column_stack([rng.integers(0, 250, 80), rng.integers(0, 250, 80)])
    return SpikeRaster(spikes=spikes, n_neurons=250, duration_ms=250)


def _points(ax) -> int:
    return sum(len(c.get_offsets()) for c in ax.collections)


def test_plot_firing_map_draws_every_spike_coloured_by_type():
    raster = _raster(0)
    ax = plot_firing_map(raster, input_end_ms=150, title="event 3")
    assert _points(ax) == raster.n_spikes
    inh = (raster.spikes[:, 1] >= 200).sum()
    assert len(ax.collections[1].get_offsets()) == inh
    assert ax.get_xlim() == (0.0, 250.0) and ax.get_title() == "event 3"
    assert ax.get_xlabel() == "time (ms)"


def test_plot_firing_map_accepts_a_spike_list_or_a_firing_map():
    raster = _raster(1)
    from_list = plot_firing_map(raster.spikes, n_neurons=250, duration_ms=250)
    from_map = plot_firing_map(raster.to_firing_map())
    unique = np.unique(raster.spikes, axis=0).shape[0]
    assert _points(from_list) == raster.n_spikes and _points(from_map) == unique
    with pytest.raises(DataError, match="spike list of shape"):
        plot_firing_map(np.zeros((3, 3, 3)))


def test_grid_has_6_keep_and_6_give_panels(tmp_path):
    keep = [_raster(k) for k in range(6)]
    give = [_raster(10 + k) for k in range(7)]  # only the first 6 are drawn
    fig = plot_firing_maps_grid(keep, give)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == [f"keep {k}" for k in range(1, 7)] + [f"give {k}" for k in range(1, 7)]
    fig.savefig(tmp_path / "fig7.png")
    assert (tmp_path / "fig7.png").stat().st_size > 1000
