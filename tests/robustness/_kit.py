"""Shared pieces of the bad-input suite: a tiny dataset, file edits, hashes, CLI checks.

Every case of the suite builds its input files in a fresh folder, hashes them, feeds them
to the library or the CLI, and checks three things: the error is a CTTMError subclass (on
the CLI: exit status 1, one line, no traceback), its message names what is at fault (file,
row, channel or option), and no input file changed.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from typer.testing import CliRunner

from cttm.data.segment import Annotations, Recording
from cttm.data.tables import save_dataset
from cttm.exceptions import CTTMError

CHANNELS = ("c0", "c1", "c2")
RATE_HZ = 20.0
N_SAMPLES = 200  # 10 s per trial
ONSETS_S = 0.2 + 1.2 * np.arange(8)  # events.tsv rows 2..9 (line 1 is the header)
LABELS = ["give", "keep"] * 4


def write_tiny_dataset(root: Path, *, signal_format: str = "csv", n_subjects: int = 3,
                       seed: int = 0) -> Path:
    """Three subjects, one trial each, 3 channels at 20 Hz, 8 events per trial.

    Give events raise c0 by 3 for their 20 samples, so a model has something to learn.
    """
    rng = np.random.default_rng(seed)
    recordings, tables = [], []
    for s in range(n_subjects):
        signals = rng.normal(size=(N_SAMPLES, len(CHANNELS)))
        for onset, label in zip(ONSETS_S, LABELS, strict=True):
            if label == "give":
                i = round(onset * RATE_HZ)
                signals[i:i + 20, 0] += 3.0
        recordings.append(Recording(signals=signals, channel_names=CHANNELS,
                                    sample_rate_hz=RATE_HZ, subject=f"S{s}", trial=1))
        tables.append(Annotations(onset_s=ONSETS_S, duration_s=np.full(8, 1.0),
                                  label=np.array(LABELS)))
    return save_dataset(root, recordings, tables, name="tiny", signal_format=signal_format)


def hashes(root: Path) -> dict[str, str]:
    """SHA-256 of every file under `root` (relative path -> digest)."""
    root = Path(root)
    if root.is_file():
        return {root.name: hashlib.sha256(root.read_bytes()).hexdigest()}
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def replace_text(path: Path, old: str, new: str) -> None:
    text = path.read_text(encoding="utf-8")
    if old not in text:
        raise AssertionError(f"fixture edit: {old!r} not in {path}")
    path.write_text(text.replace(old, new, 1), encoding="utf-8")


def set_line(path: Path, line: int, text: str) -> None:
    """Replace line `line` (1-based, as an editor counts) of a text file."""
    lines = path.read_text(encoding="utf-8").splitlines()
    lines[line - 1] = text
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def set_cell(path: Path, line: int, column: int, value: str, sep: str = ",") -> None:
    """Replace one cell of a CSV/TSV file (line 1-based, column 0-based)."""
    lines = path.read_text(encoding="utf-8").splitlines()
    cells = lines[line - 1].split(sep)
    cells[column] = value
    lines[line - 1] = sep.join(cells)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def signals_of(root: Path, subject: str = "S0") -> Path:
    folder = root / f"sub-{subject}" / "trial-1"
    found = [p for p in (folder / "signals.csv", folder / "signals.parquet") if p.is_file()]
    return found[0] if found else folder / "signals.csv"


def events_of(root: Path, subject: str = "S0") -> Path:
    return root / f"sub-{subject}" / "trial-1" / "events.tsv"


@dataclass(frozen=True)
class Case:
    """One kind of bad input.

    build(folder) writes the inputs into `folder` and returns what the call needs (a path,
    or an argv list for the CLI); `needles` are texts the message must contain (a callable
    gets the folder); `error` is the CTTMError subclass the library raises.
    """

    id: str
    build: Callable[[Path], Any]
    needles: Sequence[str] | Callable[[Path], Sequence[str]] = ()
    error: type[CTTMError] = CTTMError
    defect: str = ""  # the defect of the issue this case reproduces, if any
    extra: dict[str, Any] = field(default_factory=dict)

    def needles_for(self, folder: Path) -> list[str]:
        n = self.needles(folder) if callable(self.needles) else self.needles
        return [str(x) for x in n]


_runner = CliRunner()


def run_cli(argv: Sequence[Any]) -> Any:
    from cttm.cli import app

    return _runner.invoke(app, [str(a) for a in argv])


def assert_cli_error(result: Any, needles: Sequence[str], *, only_line: bool = True) -> str:
    """Exit status 1, no traceback, exactly one 'error:' line naming every needle."""
    out = result.output
    assert result.exit_code == 1, f"exit {result.exit_code}: {out}"
    assert "Traceback" not in out, out
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        f"{type(result.exception).__name__} escaped: {result.exception}")
    lines = [ln for ln in out.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("error:")]
    assert len(errors) == 1, out
    if only_line:
        assert lines == errors, f"more than the error line: {out}"
    assert "internal error" not in errors[0], errors[0]
    for needle in needles:
        assert needle in errors[0], f"{needle!r} not in {errors[0]!r}"
    return errors[0]


def assert_names(message: str, needles: Sequence[str]) -> None:
    assert "Traceback" not in message
    assert "np.float64(" not in message and "np.int64(" not in message, message
    for needle in needles:
        assert needle in message, f"{needle!r} not in {message!r}"
