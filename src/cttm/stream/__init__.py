"""Live prediction: streaming predictor, LSL inlets/outlets, replay (docs/architecture.md).

`cttm.stream.predictor` (no LSL), `cttm.stream.grid` (causal sample-and-hold of live
streams), `cttm.stream.lsl` (pylsl, the ``[live]`` extra), `cttm.stream.replay`.
Names are imported on first use, so importing `cttm.stream` loads neither pylsl nor models.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "Decision",
    "Replayer",
    "SampleGrid",
    "StreamingPredictor",
    "StreamingSpec",
    "TriggerPolicy",
]

_WHERE = {
    "Decision": "cttm.stream.predictor",
    "StreamingPredictor": "cttm.stream.predictor",
    "StreamingSpec": "cttm.stream.predictor",
    "TriggerPolicy": "cttm.stream.predictor",
    "SampleGrid": "cttm.stream.grid",
    "Replayer": "cttm.stream.replay",
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(_WHERE[name]), name)
    raise AttributeError(f"module 'cttm.stream' has no attribute {name!r}")
