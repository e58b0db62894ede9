"""The streaming pieces are public, and the README's own-loop example runs as written."""

import contextlib
import io
import re
from pathlib import Path

import cttm

README = Path(__file__).resolve().parents[2] / "README.md"


def test_streaming_names_are_on_the_public_surface():
    from cttm.stream.modelfile import load_streaming_model, save_streaming_model
    from cttm.stream.predictor import StreamingPredictor, StreamingSpec, TriggerPolicy

    for name, value in (("load_streaming_model", load_streaming_model),
                        ("save_streaming_model", save_streaming_model),
                        ("StreamingPredictor", StreamingPredictor),
                        ("StreamingSpec", StreamingSpec), ("TriggerPolicy", TriggerPolicy)):
        assert name in cttm.__all__ and getattr(cttm, name) is value


def test_the_readme_example_of_an_own_loop_runs_and_decides(lr_event_model, tmp_path):
    text = README.read_text(encoding="utf-8")
    section = text.split("### Your own loop, without LSL", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    model, spec = lr_event_model
    path = cttm.save_streaming_model(model, spec, tmp_path / "m.cttm.npz")
    assert '"runs/live/cttm-event.cttm.npz"' in code
    code = code.replace('"runs/live/cttm-event.cttm.npz"', repr(str(path)))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    lines = out.getvalue().splitlines()
    assert lines and all(re.fullmatch(r"\d+\.\d\d s: give, P = \d\.\d\d after \d+ samples",
                                      line) for line in lines)
