"""Streaming model files: the model and its streaming settings travel together, verified."""

import json

import numpy as np
import pytest

from cttm.exceptions import ModelFileError
from cttm.stream.modelfile import load_streaming_model, save_streaming_model
from cttm.stream.predictor import TriggerPolicy


def test_saved_streaming_model_predicts_the_same_and_keeps_its_settings(cttm_event_model,
                                                                        tmp_path,
                                                                        held_out_trial):
    model, spec = cttm_event_model
    spec = spec.with_policy(TriggerPolicy(threshold=0.6, min_samples=3, holdoff_s=1.0))
    path = save_streaming_model(model, spec, tmp_path / "m.cttm.npz")
    loaded, loaded_spec, sha = load_streaming_model(path)
    assert loaded_spec == spec and len(sha) == 64
    x = held_out_trial[0].signals[:7]
    np.testing.assert_array_equal(loaded.predict_proba([x], tau=spec.tau_at(7)),
                                  model.predict_proba([x], tau=spec.tau_at(7)))


def test_settings_of_another_model_file_are_refused(cttm_event_model, tmp_path):
    model, spec = cttm_event_model
    path = save_streaming_model(model, spec, tmp_path / "m.cttm.npz")
    companion = path.with_name(path.name + ".stream.json")
    if not companion.exists():
        pytest.skip("settings live inside the model file (covered by its digest)")
    data = json.loads(companion.read_text())
    data["model_sha256"] = "0" * 64
    companion.write_text(json.dumps(data))
    with pytest.raises(ModelFileError, match="belong to another model file"):
        load_streaming_model(path)
    companion.unlink()
    with pytest.raises(ModelFileError, match="no streaming settings"):
        load_streaming_model(path)
