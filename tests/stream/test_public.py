"""The streaming pieces are public, and the own-loop examples of docs/live.md and the
README run as written."""

import contextlib
import io
import re
from pathlib import Path

import cttm

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
LIVE_DOC = ROOT / "docs" / "live.md"


def test_streaming_names_are_on_the_public_surface():
    from cttm.stream.modelfile import load_streaming_model, save_streaming_model
    from cttm.stream.predictor import StreamingPredictor, StreamingSpec, TriggerPolicy

    for name, value in (("load_streaming_model", load_streaming_model),
                        ("save_streaming_model", save_streaming_model),
                        ("StreamingPredictor", StreamingPredictor),
                        ("StreamingSpec", StreamingSpec), ("TriggerPolicy", TriggerPolicy)):
        assert name in cttm.__all__ and getattr(cttm, name) is value


def _run(code: str, name: str) -> list[str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, name, "exec"), {})
    return out.getvalue().splitlines()


def _decides(lines: list[str]) -> bool:
    return bool(lines) and all(re.fullmatch(
        r"\d+\.\d\d s: give, P = \d\.\d\d after \d+ samples", line) for line in lines)


def test_the_live_doc_example_of_an_own_loop_runs_and_decides(lr_event_model, tmp_path):
    text = LIVE_DOC.read_text(encoding="utf-8")
    section = text.split("## Your own loop, without LSL", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    model, spec = lr_event_model
    path = cttm.save_streaming_model(model, spec, tmp_path / "m.cttm.npz")
    assert '"runs/live/cttm-event.cttm.npz"' in code
    code = code.replace('"runs/live/cttm-event.cttm.npz"', repr(str(path)))
    assert _decides(_run(code, "docs/live.md"))


def test_the_readme_example_predicts_and_decides(lr_event_model, tmp_path):
    text = README.read_text(encoding="utf-8")
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    model, spec = lr_event_model
    path = cttm.save_streaming_model(model, spec, tmp_path / "m.cttm.npz")
    for name in ('"models/lr.cttm.npz"', '"runs/live/cttm-event.cttm.npz"'):
        assert name in code
        code = code.replace(name, repr(str(path)))
    # the fixture's model was fitted at τ = 0.25, 0.5, 0.75, 1 (`cttm train`: 0.1 ... 1.0)
    assert "[0.3, 1.0]" in code
    code = code.replace("[0.3, 1.0]", "[0.5, 1.0]") + "\nprint(labels.shape, proba.shape)\n"
    lines = _run(code, "README.md")
    n_events = len(cttm.simulate(cttm.SimulatorConfig(n_subjects=2, n_trials=1),
                                 seed=1).events)
    assert lines[-1] == f"({2}, {n_events}) ({2}, {n_events}, 2)"
    assert _decides(lines[:-1])
