"""The one dataset grammar every command reads, and the loaders behind it.

A dataset spec is one of

- ``synthetic`` — the built-in simulator (12 subjects × 5 trials, §V-A);
  ``synthetic:S`` for S subjects, ``synthetic:SxT`` for S subjects × T trials each;
- ``hri:PATH``, ``watch``, ``blink`` — the public event sets (`cttm.data.public`);
- a dataset folder (with ``dataset.toml``; `cttm import` and `cttm simulate` write them);
- an ``.xdf`` recording (continuous recordings only: commands that need cut events read
  its marker stream through `cttm.deploy`).

`parse_spec` turns the text into a `DatasetSpec` (a ConfigError names what is wrong);
`load_events` gives the cut events of a spec (`DatasetInfo`), `load_recordings` its
continuous recordings and annotations (the simulator and dataset folders hold them; the
public sets hold cut events only).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cttm.data.events import EventSet
from cttm.data.segment import Annotations, Recording
from cttm.exceptions import ConfigError

__all__ = ["NAMED_DATASETS", "DatasetInfo", "DatasetSpec", "SPEC_HELP", "load_events",
           "load_recordings", "parse_spec"]

NAMED_DATASETS = ("hri", "watch", "blink")
SPEC_HELP = ("'synthetic' (or 'synthetic:S' / 'synthetic:SxT': S subjects × T trials), "
             "'hri:PATH', 'watch', 'blink', or a dataset folder")
_SIZE = re.compile(r"^(\d+)(?:x(\d+))?$")


@dataclass(frozen=True)
class DatasetSpec:
    """A parsed dataset spec.

    Attributes
    ----------
    kind : ``"synthetic"``, ``"named"``, ``"folder"`` or ``"xdf"``.
    text : the spec as given.
    n_subjects, n_trials : the simulator's size (``synthetic`` only; None = default).
    name : ``hri``, ``watch`` or ``blink`` (``named`` only).
    path : the folder or file (``folder``, ``xdf``; and ``hri:PATH``'s PATH).
    """

    kind: str
    text: str
    n_subjects: int | None = None
    n_trials: int | None = None
    name: str | None = None
    path: Path | None = None


@dataclass(frozen=True)
class DatasetInfo:
    """A resolved dataset: its events and how to credit it."""

    name: str
    events: EventSet
    source: str = ""
    licence: str = ""
    notes: str = ""
    split: np.ndarray | None = None  # a given "train"/"test" split, used as the one fold
    units: tuple[str, ...] = ()  # one per channel where the source gives them


def parse_spec(text: str | Path) -> DatasetSpec:
    """Parse a dataset spec (module docstring); ConfigError for one that names nothing."""
    spec = str(text)
    head, sep, rest = spec.partition(":")
    if head == "synthetic":
        if not sep:
            return DatasetSpec("synthetic", spec)
        match = _SIZE.match(rest.strip().lower())
        if not match or int(match.group(1)) < 1 or (match.group(2) and int(match.group(2)) < 1):
            raise ConfigError(f"Dataset {spec!r}: write 'synthetic:SUBJECTS' or "
                              "'synthetic:SUBJECTSxTRIALS' with positive numbers, e.g. "
                              "'synthetic:6x3'.")
        return DatasetSpec("synthetic", spec, n_subjects=int(match.group(1)),
                           n_trials=int(match.group(2)) if match.group(2) else None)
    if head in NAMED_DATASETS:
        return DatasetSpec("named", spec, name=head, path=Path(rest) if rest else None)
    path = Path(spec)
    if path.suffix.lower() == ".xdf":
        if not path.is_file():
            raise ConfigError(f"{path}: no such XDF file.")
        return DatasetSpec("xdf", spec, path=path)
    if not path.exists():
        raise ConfigError(f"Unknown dataset {spec!r}: not {SPEC_HELP} that exists.")
    if not path.is_dir():
        raise ConfigError(f"Dataset {spec!r} is a file; a dataset is {SPEC_HELP}.")
    return DatasetSpec("folder", spec, path=path)


def _simulated(spec: DatasetSpec, seed: int):
    from cttm.data.synthetic import SimulatorConfig, simulate

    sizes = {}
    if spec.n_subjects is not None:
        sizes["n_subjects"] = spec.n_subjects
    if spec.n_trials is not None:
        sizes["n_trials"] = spec.n_trials
    cfg = SimulatorConfig(**sizes)
    return cfg, (simulate(cfg, seed=seed) if sizes else simulate(seed=seed))


def load_events(text: str | Path | DatasetSpec, *, seed: int = 0,
                nan_policy: str = "raise") -> DatasetInfo:
    """The cut events of a dataset spec.

    `seed` is the simulator's (``synthetic`` only); `nan_policy` ("raise" or
    "interpolate") applies to a dataset folder's recordings.
    """
    spec = text if isinstance(text, DatasetSpec) else parse_spec(text)
    if spec.kind == "synthetic":
        _, ds = _simulated(spec, seed)
        return DatasetInfo(name=f"{ds.name} (seed {seed})", events=ds.events,
                           source="cttm.data.synthetic (built-in simulator)",
                           notes="simulated data: not the paper's recordings",
                           units=tuple(str(u) for u in ds.units))
    if spec.kind == "named":
        from cttm.data.public import load_named_dataset

        pub = load_named_dataset(spec.text)
        return DatasetInfo(name=pub.name, events=pub.events, source=pub.source,
                           licence=pub.licence, notes="; ".join(pub.notes)
                           if isinstance(pub.notes, list | tuple) else str(pub.notes),
                           split=pub.split)
    if spec.kind == "xdf":
        raise ConfigError(f"{spec.path}: an XDF recording is continuous; import it into a "
                          "dataset folder first (`cttm import`), or predict on it with "
                          "`cttm predict MODEL FILE.xdf`.")
    from cttm.data.tables import load_dataset

    loaded = load_dataset(spec.path, nan_policy=nan_policy)
    return DatasetInfo(name=loaded.name, events=loaded.events, source=str(spec.path),
                       units=tuple(str(u) for u in loaded.units))


def load_recordings(text: str | Path | DatasetSpec, *, seed: int = 0,
                    n_subjects: int | None = None, nan_policy: str = "raise",
                    ) -> tuple[str, list[Recording], list[Annotations]]:
    """The continuous recordings (and their annotations) of a dataset spec.

    ``synthetic`` (the simulator) and dataset folders hold them; the public event sets
    hold cut events only. `n_subjects` keeps the first N subjects (sorted by name).
    """
    spec = text if isinstance(text, DatasetSpec) else parse_spec(text)
    if spec.kind == "synthetic":
        if n_subjects is not None:
            spec = DatasetSpec("synthetic", spec.text, n_subjects=n_subjects,
                               n_trials=spec.n_trials)
        cfg, ds = _simulated(spec, seed)
        return (f"{ds.name} (seed {seed}, {cfg.n_subjects} subjects)", list(ds.recordings),
                list(ds.annotations))
    if spec.kind != "folder":
        raise ConfigError(
            f"This command needs continuous recordings: 'synthetic' or a dataset folder "
            f"(cttm import). Got {spec.text!r}; the public event sets (hri, watch, blink) "
            "hold cut events only.")
    from cttm.data.tables import load_dataset

    loaded = load_dataset(spec.path, nan_policy=nan_policy)
    recs, anns = list(loaded.recordings), list(loaded.annotations)
    if n_subjects is not None:
        keep = set(sorted({r.subject for r in recs})[:n_subjects])
        pairs = [(r, a) for r, a in zip(recs, anns, strict=True) if r.subject in keep]
        recs, anns = [p[0] for p in pairs], [p[1] for p in pairs]
    return loaded.name, recs, anns

