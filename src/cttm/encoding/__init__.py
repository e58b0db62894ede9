"""Encoding (§IV-B): percentile quantiser, level → neuron map and stimulus schedule.

Turns the selected features of `cttm.features` into the input of a spiking network:
levels q ∈ [0, V − 1] per sample, the 5 neurons of each level, and the (t_ms, neuron)
pairs that stimulate them.
"""

from cttm.encoding.mapping import level_neuron_map, stimulus_schedule
from cttm.encoding.quantize import PercentileQuantizer, quantize_levels

__all__ = ["PercentileQuantizer", "level_neuron_map", "quantize_levels", "stimulus_schedule"]
