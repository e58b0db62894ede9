"""A wrong parameter or option is a ConfigError naming it, raised before any file is read.

Data errors (a file's content, a recording, an annotation) stay DataError; these are the
parameters of the data readers that a user sets directly or through a manifest or the CLI.
"""

import numpy as np
import pytest

from cttm.data.annotations import label_grid, read_annotations
from cttm.data.elan import read_eaf
from cttm.data.labels import annotations_from_values
from cttm.data.public import blink_dataset, load_named_dataset, watch_dataset
from cttm.data.segment import Annotations, Recording, segment
from cttm.data.tables import save_dataset
from cttm.data.xdf import markers_to_annotations, read_xdf
from cttm.descriptors.nhnf import bin_edges
from cttm.exceptions import ConfigError, DataError

MISSING = "/nonexistent/recording"


def _recording():
    return Recording(signals=np.zeros((40, 2)), channel_names=("a", "b"),
                     sample_rate_hz=20.0, subject="s1", trial=1)


def _annotations():
    return Annotations(onset_s=np.array([0.1]), duration_s=np.array([0.5]),
                       label=np.array(["give"]))


CASES = {
    "xdf sample rate": (lambda: read_xdf(MISSING + ".xdf", sample_rate_hz=0), "sample_rate_hz"),
    "xdf clock reset": (lambda: read_xdf(MISSING + ".xdf", on_clock_reset="keep"),
                        "on_clock_reset"),
    "xdf gap factor": (lambda: read_xdf(MISSING + ".xdf", gap_factor=1.0), "gap_factor"),
    "marker label map": (lambda: markers_to_annotations([1.0], ["give"],
                                                        label_map={"give": "yes"}),
                         "label_map values"),
    "value label map": (lambda: annotations_from_values([0.0], [1.0], ["a"],
                                                        label_map={"a": "request"}),
                        "label_map values"),
    "value offset": (lambda: annotations_from_values([0.0], [1.0], ["give"],
                                                     offset_s=float("nan")), "offset_s"),
    "eaf sync half given": (lambda: read_eaf(MISSING + ".eaf", "turns", sync_tier="sync"),
                            "both sync_tier"),
    "eaf offset and sync": (lambda: read_eaf(MISSING + ".eaf", "turns", offset_s=1.0,
                                             sync_tier="sync", sync_time_s=2.0),
                            "either offset_s or a sync tier"),
    "eaf offset": (lambda: read_eaf(MISSING + ".eaf", "turns", offset_s=float("inf")),
                   "offset_s"),
    "annotation tier": (lambda: read_annotations(MISSING + ".TextGrid"), "tier=..."),
    "grid duration": (lambda: label_grid(_annotations(), 0.0), "duration_s"),
    "grid rate": (lambda: label_grid(_annotations(), 1.0, rate_hz=-20), "rate_hz"),
    "nan policy": (lambda: segment(_recording(), _annotations(), nan_policy="drop"),
                   "nan_policy"),
    "signal format": (lambda: save_dataset("/nonexistent", [_recording()], [_annotations()],
                                           signal_format="xlsx"), "signal_format"),
    "watch event length": (lambda: watch_dataset(event_s=3.0), "event_s"),
    "blink event length": (lambda: blink_dataset(MISSING, max_samples=41), "max_samples"),
    "dataset name": (lambda: load_named_dataset("mnist"), "Unknown dataset 'mnist'"),
    "hri without folder": (lambda: load_named_dataset("hri"), "needs its folder"),
    "watch with folder": (lambda: load_named_dataset("watch:/data"), "takes no path"),
    "nhnf bins": (lambda: bin_edges(250, 0), "n_bins"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_wrong_parameter_is_a_config_error_naming_it(case):
    call, words = CASES[case]
    with pytest.raises(ConfigError, match=words.replace(".", r"\.")) as info:
        call()
    assert not isinstance(info.value, DataError)


def test_a_data_error_is_still_a_data_error():
    with pytest.raises(DataError, match="unknown annotation value 'chat'"):
        annotations_from_values([0.0], [1.0], ["chat"])
    with pytest.raises(DataError, match="unknown annotation format"):
        read_annotations(MISSING + ".csv")
