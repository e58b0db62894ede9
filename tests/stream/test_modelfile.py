"""Streaming model files: the model and its streaming settings travel together, verified."""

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


def test_streaming_settings_are_covered_by_the_digest_and_required(lr_event_model,
                                                                    tmp_path):
    from cttm.models.persist import save_model

    model, spec = lr_event_model  # every estimator has model files
    path = save_streaming_model(model, spec, tmp_path / "lr.cttm.npz")
    assert load_streaming_model(path)[1] == spec
    plain = save_model(model, tmp_path / "plain.cttm.npz")
    with pytest.raises(ModelFileError, match="holds no streaming settings"):
        load_streaming_model(plain)
    # Editing the settings inside the file breaks its digest.
    import io
    import zipfile

    edited = tmp_path / "edited.cttm.npz"
    changed = False
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(edited, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            text = str(np.load(io.BytesIO(data), allow_pickle=False)) if data[:6] == \
                b"\x93NUMPY" and b"threshold" in data.replace(b"\x00", b"") else None
            if text is not None and '"threshold": 0.5' in text:
                buf = io.BytesIO()
                np.save(buf, np.array(text.replace('"threshold": 0.5', '"threshold": 0.1')))
                data, changed = buf.getvalue(), True
            dst.writestr(item, data)
    assert changed
    with pytest.raises(ModelFileError):
        load_streaming_model(edited)
