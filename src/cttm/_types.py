"""Array aliases and the shape conventions of cttm, stated once.

Conventions used everywhere:

- An *event matrix* X_k (§III) is a float64 array of shape (L_k, M): time-major, L_k
  samples at the dataset's sample rate, M channels.
- A *ragged batch* is a sequence of event matrices with equal M and varying L_k.
- Labels y are int arrays with 1 = turn-giving and 0 = turn-keeping.
- Inside `cttm.snn` time is in milliseconds (1 ms steps); neuron indices 0..N_exc-1 are
  excitatory, N_exc..N-1 inhibitory.
- A spike list is an int array of shape (K, 2) with columns (t_ms, neuron), or (K, 3)
  with columns (event, t_ms, neuron) for a batch.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeAlias

import numpy as np
import numpy.typing as npt

__all__ = [
    "FloatArray",
    "IntArray",
    "BoolArray",
    "EventMatrix",
    "RaggedEvents",
    "GIVE",
    "KEEP",
    "LABEL_NAMES",
]

FloatArray: TypeAlias = npt.NDArray[np.float64]
IntArray: TypeAlias = npt.NDArray[np.int64]
BoolArray: TypeAlias = npt.NDArray[np.bool_]
EventMatrix: TypeAlias = FloatArray
RaggedEvents: TypeAlias = Sequence[FloatArray]

GIVE = 1
KEEP = 0
LABEL_NAMES = {GIVE: "give", KEEP: "keep"}
