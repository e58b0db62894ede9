"""The same network in Brian2, for the cross-check test and the benchmark only.

Brian2 is optional (``pip install brian2``; it is imported inside the functions). The
model reproduces the conventions of `reference.py` with Brian2's schedule slots:

- ``start``: the synaptic input I of the step is cleared;
- ``thresholds``: v ≥ 30 is a spike of this step (step 1);
- ``synapses``: a spike detected at step t_f over a delay-D synapse is delivered with a
  Brian2 delay of D − 1 ms, i.e. in step t_f + D − 1 (step 3), by ``I_post += w``;
- ``resets``: v ← c, u ← u + d;
- ``end``: I + stimulus, two half-steps of v, one of u (steps 4–5), as explicit code.

Each event runs from the reset state: events are laid end to end with a gap of
max_delay + 1 ms in which every neuron is held at the reset state, so that no spike
crosses into the next event. Compiled without fast-math or contraction (FMA off).

Brian2 delivers a step's arrivals in spike-queue order (t_f ascending, then synapse
index, which we create p-major, m-minor), the oracle's summation order. With FMA off it
reproduces the oracle's 50 responses spike for spike (Brian2 2.9, cython and
cpp_standalone), so the cross-check test asserts identical spike trains. Should a future
Brian2 reorder the v update (it passes expressions through sympy), the test's message
says so and the spike counts are reported alongside.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cttm._types import IntArray
from cttm.exceptions import OptionalDependencyError
from cttm.snn.raster import RasterBatch
from cttm.snn.topology import Network

__all__ = ["brian2_responses"]

_SAFE_FLAGS = ["-O3", "-ffp-contract=off", "-fno-fast-math", "-w"]


def _brian2() -> Any:
    try:
        import brian2
    except ImportError:
        raise OptionalDependencyError(
            "The Brian2 cross-check needs brian2: pip install brian2"
        ) from None
    return brian2


def brian2_responses(
    network: Network,
    stimulus_neuron_per_ms: list[IntArray],
    durations_ms: list[int] | IntArray,
    *,
    target: str = "cython",
    stimulus_current: float = 20.0,
    build_dir: str | None = None,
) -> tuple[RasterBatch, dict[str, float]]:
    """Frozen-weight responses simulated by Brian2.

    Parameters
    ----------
    network : Network
    stimulus_neuron_per_ms : list of ndarray of shape (≤ T_e,), int
        Per event, the neuron driven with ``stimulus_current`` in each ms, −1 for none.
    durations_ms : sequence of int
        T_e of each event.
    target : {"cython", "numpy", "cpp_standalone"}
        Brian2's code-generation target.
    build_dir : str, optional
        Where ``cpp_standalone`` writes its project (a temporary folder by default).

    Returns
    -------
    batch : RasterBatch
        Spikes (event, t_ms, neuron) per event.
    timing : dict
        ``run_s``: wall time of Brian2's ``run`` (for ``cpp_standalone`` including code
        generation and compilation); ``sim_s``: the simulation alone (Brian2's own
        measurement for ``cpp_standalone``, else ``run_s``).
    """
    b2 = _brian2()
    import tempfile
    import time

    durations = np.asarray(durations_ms, dtype=np.int64)
    gap = network.max_delay_ms + 1
    starts = np.concatenate([[0], np.cumsum(durations + gap)[:-1]]).astype(np.int64)
    total = int(starts[-1] + durations[-1] + gap) if len(durations) else 0
    ext = np.full(total, -1, dtype=np.int64)
    active = np.zeros(total, dtype=np.float64)
    for k, sched in enumerate(stimulus_neuron_per_ms):
        used = min(len(sched), int(durations[k]))
        ext[starts[k] : starts[k] + used] = sched[:used]
        active[starts[k] : starts[k] + durations[k]] = 1.0

    b2.start_scope()
    if target == "cpp_standalone":
        b2.set_device(
            "cpp_standalone", directory=build_dir or tempfile.mkdtemp(), build_on_run=True
        )
    else:
        b2.set_device("runtime")
        b2.prefs.codegen.target = target
    b2.prefs.codegen.cpp.extra_compile_args_gcc = list(_SAFE_FLAGS)
    b2.prefs.codegen.loop_invariant_optimisations = False
    b2.defaultclock.dt = 1 * b2.ms

    n = network.n_neurons
    ext_arr = b2.TimedArray(ext.astype(np.float64), dt=1 * b2.ms)
    gate = b2.TimedArray(active, dt=1 * b2.ms)
    group = b2.NeuronGroup(
        n,
        "v : 1\nu : 1\nI : 1\na : 1\nb : 1\nc : 1\nd : 1",
        threshold="v >= 30",
        reset="v = c\nu = u + d",
        method="exact",
        namespace={"ext_arr": ext_arr, "gate": gate, "stim_current": stimulus_current,
                   "v_init": network.v_init_mv},
    )
    group.a, group.b, group.c, group.d = network.a, network.b, network.c, network.d
    group.v = network.v_init_mv
    group.u = network.b * network.v_init_mv
    group.run_regularly("I = 0", when="start")
    group.run_regularly(
        "\n".join([
            "stim = stim_current * int(abs(ext_arr(t) - i) < 0.5)",
            "inp = I + stim",
            "vn = v + 0.5 * ((0.04 * v + 5) * v + 140 - u + inp)",
            "vn = vn + 0.5 * ((0.04 * vn + 5) * vn + 140 - u + inp)",
            "un = u + a * (b * vn - u)",
            "act = gate(t)",
            "v = act * vn + (1 - act) * v_init",
            "u = act * un + (1 - act) * (b * v_init)",
        ]),
        when="end",
    )
    syn = b2.Synapses(group, group, "w : 1", on_pre="I_post += w")
    pre = np.repeat(np.arange(n), network.n_synapses)  # (p, m) order: p-major, m-minor
    syn.connect(i=pre, j=network.post.ravel())
    syn.w = network.weights.ravel()
    syn.delay = (network.delay_ms.ravel() - 1) * b2.ms
    monitor = b2.SpikeMonitor(group)
    t0 = time.perf_counter()
    b2.run(total * b2.ms)
    run_s = time.perf_counter() - t0
    sim_s = run_s
    if target == "cpp_standalone":
        sim_s = float(getattr(b2.device, "_last_run_time", run_s) or run_s)
    t_ms = np.round(np.asarray(monitor.t / b2.ms)).astype(np.int64)
    neuron = np.asarray(monitor.i, dtype=np.int64)
    if target == "cpp_standalone":
        b2.device.reinit()
        b2.device.activate()
        b2.set_device("runtime")
    event = np.searchsorted(starts, t_ms, side="right") - 1
    local = t_ms - starts[event]
    keep = local < durations[event]  # the gaps are silent by construction
    order = np.lexsort((neuron[keep], local[keep], event[keep]))
    spikes = np.column_stack([event[keep], local[keep], neuron[keep]])[order]
    batch = RasterBatch(spikes=spikes, durations_ms=durations, n_neurons=n)
    return batch, {"run_s": run_s, "sim_s": sim_s}
