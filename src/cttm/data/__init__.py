"""Data: recordings, annotations and turn events, from files, the simulator or public sets.

Everything here ends in an `EventSet`: the ragged event matrices X_k of shape (L_k, M)
with labels y_k (1 = give, 0 = keep), subjects, trial ids, channel names and the sample
rate (§III; docs/methods.md §1). Where each part lives:

=====================  ===================================================================
module                 what it offers
=====================  ===================================================================
``events``             `EventSet` (subset, truncate to τ, summary), `prefix_length`
                       (the rule of `cttm._prefix`)
``segment``            `Recording` (one trial's signals), `Annotations` (give/keep
                       intervals), `segment` / `segment_many` → EventSet with a
                       `SegmentReport`, `interpolate_nans`, `concatenate_events`
``tables``             CSV / Parquet datasets on disk: `save_dataset`, `load_dataset`
                       (→ `LoadedDataset`), `read_signals`, `read_events_tsv`, `read_toml`,
                       `read_events_table` and `signals_columns` (tables given to predict)
``xdf``                XDF recordings (pyxdf): `list_streams`, `read_xdf` (resampled onto
                       one grid, → `XdfReport` with `Gap` s), `markers_to_annotations`,
                       `sample_and_hold`
``labels``             `annotations_from_values` (values → give/keep, annotation clock →
                       recording clock), `DEFAULT_LABEL_MAP`, `import_pympi`
``annotations``        TextGrid and events.tsv readers, `read_annotations` (by suffix),
                       `shift_annotations`, `label_grid` and `agreement` (Cohen's κ)
``elan``               ELAN .eaf tiers (pympi-ling): `list_tiers`, `read_eaf`,
                       `sync_offset_s`
``importer``           a manifest of XDF sessions → a dataset folder: `read_manifest`,
                       `import_manifest` (→ `ImportSummary`)
``channels``           the paper's 50 channel names and units: `PAPER_CHANNELS`,
                       `PAPER_UNITS`, `EEG_SITES`
``synthetic``          the surgical turn-taking simulator: `SimulatorConfig`, `simulate`
                       (→ `SyntheticDataset`), `simulate_trial` (one trial of it),
                       `SubjectProfile`, `CUE_NAMES`
``public``             public datasets converted in memory (docs/methods.md §9):
                       `load_named_dataset` ("hri:PATH", "watch", "blink"), `load_hri`,
                       `load_watch`, `load_blink`, `read_ts`, `PublicDataset`
``specs``              the one dataset grammar of every command: `parse_spec`
                       (→ `DatasetSpec`), `load_events` (→ `DatasetInfo`),
                       `load_recordings` (continuous recordings and annotations)
=====================  ===================================================================

The names in ``__all__`` can be imported from `cttm.data` directly (the `segment`
function as `cttm.data.segment.segment` or `cttm.segment`: the name ``cttm.data.segment``
is its module's); each submodule loads on first use, so importing one part does not
import the others (nor pyxdf or pympi-ling, which load only when a file of theirs is read).

>>> from cttm.data import EventSet, prefix_length
>>> prefix_length(10, 0.3)
3
"""

from cttm._lazy import lazy_attributes

_MODULES = {
    "events": ("EventSet", "prefix_length"),
    # `segment` the function is not re-exported: the name is its module's.
    "segment": ("Annotations", "Recording", "SegmentReport", "concatenate_events",
                "interpolate_nans", "segment_many"),
    "tables": ("TABLE_SUFFIXES", "LoadedDataset", "load_dataset", "read_events_table",
               "read_events_tsv", "read_signals", "read_toml", "save_dataset",
               "signals_columns"),
    "xdf": ("Gap", "StreamInfo", "XdfReport", "list_streams", "markers_to_annotations",
            "read_xdf", "sample_and_hold"),
    "labels": ("DEFAULT_LABEL_MAP", "annotations_from_values", "import_pympi"),
    "annotations": ("NONE_LABEL", "agreement", "label_grid", "list_textgrid_tiers",
                    "read_annotation_tsv", "read_annotations", "read_textgrid",
                    "shift_annotations"),
    "elan": ("list_tiers", "read_eaf", "sync_offset_s"),
    "importer": ("ImportSummary", "Manifest", "Session", "import_manifest", "read_manifest"),
    "channels": ("EEG_SITES", "PAPER_CHANNELS", "PAPER_UNITS"),
    "synthetic": ("CUE_CHANNELS", "CUE_NAMES", "SimulatorConfig", "SubjectProfile",
                  "SyntheticDataset", "simulate", "simulate_trial"),
    "public": ("PublicDataset", "blink_dataset", "hri_dataset", "load_blink", "load_hri",
               "load_named_dataset", "load_watch", "read_ts", "watch_dataset"),
    "specs": ("DatasetInfo", "DatasetSpec", "NAMED_DATASETS", "SPEC_HELP", "load_events",
              "load_recordings", "parse_spec"),
}
_LAZY = {name: f"cttm.data.{module}" for module, names in _MODULES.items() for name in names}

__all__ = sorted(_LAZY)


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY)
