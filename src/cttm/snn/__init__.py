"""cttm.snn: Izhikevich networks with axonal delays — wiring, STDP training and responses.

Arrays in, arrays out (time in ms): `build_network` draws a `Network`, `train_network` /
`train_networks` train it by STDP, `simulate_responses` and `simulate_prefix_responses`
return frozen-weight responses as a `RasterBatch` of spike lists, and
`simulate_prefix_counts` the spike counts of a bank of networks (one input column each).
`reference.py` is the slow test oracle the fast engine is checked against.
"""

from cttm.snn.izhikevich import (
    SPIKE_THRESHOLD_MV,
    izhikevich_step,
    neuron_parameter_arrays,
    reset_state,
)
from cttm.snn.raster import RasterBatch, SpikeRaster
from cttm.snn.simulate import (
    PrefixCounts,
    StdpRun,
    response_durations_ms,
    run_stdp,
    simulate_prefix_counts,
    simulate_prefix_responses,
    simulate_responses,
    simulate_schedules,
    train_network,
    train_networks,
)
from cttm.snn.topology import Network, build_network

__all__ = [
    "SPIKE_THRESHOLD_MV",
    "Network",
    "PrefixCounts",
    "RasterBatch",
    "SpikeRaster",
    "StdpRun",
    "build_network",
    "izhikevich_step",
    "neuron_parameter_arrays",
    "reset_state",
    "response_durations_ms",
    "run_stdp",
    "simulate_prefix_counts",
    "simulate_prefix_responses",
    "simulate_responses",
    "simulate_schedules",
    "train_network",
    "train_networks",
]
