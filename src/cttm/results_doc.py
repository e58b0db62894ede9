"""docs/results.md: one Markdown page rendered from results.json files.

The page is generated, never written by hand: `render_results_doc` reads each
results.json and gives, per file, the dataset, the command that reproduces the file,
F1(give) and macro-F1 per method and τ with their bootstrap intervals, the paired
differences to the reference method, and the early decisions. `render_headline` gives
the short F1(give) table the README shows, `render_online_table` its live table from a
`cttm evaluate-online` results.json. All are pure functions of the files, so a test can
compare the committed page with a fresh rendering byte for byte.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cttm.config import PAPER_TAUS
from cttm.evaluation.results import DEFAULT_REFERENCE, read_results
from cttm.exceptions import DataError
from cttm.models.svm import (
    DEFAULT_NEIGHBOURHOOD,
    DEFAULT_SEARCH,
    ISHII_NEIGHBOURHOOD,
    ISHII_SEARCH,
    PLUS_SEARCH,
)
from cttm.report import PAPER_NOTE, markdown_table

__all__ = ["HEADLINE_TAUS", "ONLINE_MODES", "OVERVIEW_METHODS", "OVERVIEW_TAUS",
           "reproduce_command", "render_headline", "render_online_table", "render_overview",
           "render_results", "render_results_doc"]

# The τ of the README's short table: the paper's early, middle and full observations.
HEADLINE_TAUS = (0.1, 0.3, 0.5, 1.0)

# The README's table across datasets: the paper's method, the spiking variants, the floor
# and the field's anchors, at an early and a middle observation.
OVERVIEW_METHODS = ("cttm", "cttm-plus", "cttm-joint", "prefix-lr", "minirocket", "teaser")
OVERVIEW_TAUS = (0.3, 0.5)

# The bootstrap replicates `cttm evaluate` draws unless told otherwise (--n-boot).
DEFAULT_N_BOOT = 2000

# Each searched estimator's default SVM search and climb, so that a reproducing command
# names --svm-search / --svm-neighbourhood only where a run departed from them.
_DEFAULT_SEARCHES = {
    "CTTMClassifier": (DEFAULT_SEARCH, DEFAULT_NEIGHBOURHOOD),
    "IshiiClassifier": (ISHII_SEARCH, ISHII_NEIGHBOURHOOD),
    "CTTMPlusClassifier": (PLUS_SEARCH, DEFAULT_NEIGHBOURHOOD),
}

_PUBLIC = ("hri", "watch", "blink")

EARLIER_RUNS = """\
## Earlier runs (not regenerated here)

These evaluations are not among the results.json files above, so their numbers are not
on this page; each command reproduces its results.json, which `cttm tables` renders like
the sections above. PATH is a folder with the hri release's layout.

```bash
# every method on the three public datasets (10 τ, leave-one-session/subject-out)
cttm evaluate hri:PATH --methods cttm,dtw,ishii,snn-png,snn-strings,prefix-lr --out runs/hri
cttm evaluate watch --methods cttm,dtw,ishii,snn-png,snn-strings,prefix-lr --out runs/watch
# cttm-plus against prefix-lr at four τ
cttm evaluate hri:PATH --methods cttm-plus,prefix-lr --taus 0.1,0.3,0.5,1.0 --out runs/eval-hri
cttm evaluate watch --methods cttm-plus,prefix-lr --taus 0.1,0.3,0.5,1.0 --out runs/eval-watch
cttm evaluate synthetic:6x3 --methods cttm,cttm-plus,prefix-lr --taus 0.1,0.3,0.5,1.0 \\
    --out runs/eval-synthetic-6x3
# the ablation (its table is docs/ablation.md)
cttm ablation synthetic hri:PATH watch blink --out runs/ablation --doc docs/ablation.md
# streaming evaluation on held-out continuous recordings
cttm evaluate-online synthetic:4 --methods cttm,prefix-lr --out runs/online
cttm evaluate-online synthetic:4 --methods prefix-lr --mode window --out runs/online-window
```
"""


def _on_grid(block: Mapping[str, Any], values: Sequence[Any], taus: Sequence[float]
             ) -> list[Any]:
    """A row's values on the table's τ; a row with a grid of its own (an observer
    study's) is matched by τ, and a τ it lacks shows as None."""
    own = block.get("taus")
    if own is None:
        return list(values)
    by_tau = {round(float(t), 9): v for t, v in zip(own, values, strict=True)}
    return [by_tau.get(round(float(t), 9)) for t in taus]


def _value(value: Any, interval: Sequence[float] | None = None, digits: int = 2) -> str:
    if value is None or not np.isfinite(float(value)):
        return "—"
    text = f"{float(value):.{digits}f}"
    if interval is not None and len(interval) == 2 and None not in interval \
            and np.isfinite(np.asarray(interval, dtype=float)).all():  # none: --n-boot 0
        text += f" [{float(interval[0]):.{digits}f}, {float(interval[1]):.{digits}f}]"
    return text


def _signed(value: float, low: float, high: float, p_greater: float) -> str:
    return f"{value:+.3f} [{low:+.3f}, {high:+.3f}] P(>0) {p_greater:.2f}"


def _tau_header(taus: Sequence[float]) -> list[str]:
    return ["method"] + [f"τ={float(t):g}" for t in taus]


def _metric_rows(results: Mapping[str, Any], metric: str, taus: Sequence[float]
                 ) -> list[list[Any]]:
    rows: list[list[Any]] = []
    for name, block in results["methods"].items():
        values = _on_grid(block, block[metric], taus)
        ci = block.get("ci", {}).get(metric)
        intervals = [None] * len(taus) if ci is None else _on_grid(block, ci, taus)
        rows.append([name] + [_value(v, c) for v, c in zip(values, intervals, strict=True)])
    return rows


def _all_give_floor(results: Mapping[str, Any]) -> float | None:
    floors = [b["all_give_f1"] for b in results["methods"].values() if "all_give_f1" in b]
    return float(floors[0]) if floors else None


def _tau_index(results: Mapping[str, Any], taus: Sequence[float]) -> list[int]:
    grid = [round(float(t), 9) for t in results["taus"]]
    missing = [t for t in taus if round(float(t), 9) not in grid]
    if missing:
        raise DataError(f"The results were evaluated at τ = {results['taus']}, without "
                        f"{missing}; pass taus= among them.")
    return [grid.index(round(float(t), 9)) for t in taus]


def render_headline(results: Mapping[str, Any], taus: Sequence[float] = HEADLINE_TAUS
                    ) -> str:
    """The README's short table: F1(give) per method at a few τ, and the all-give floor.

    Parameters
    ----------
    results : dict
        A results object (`cttm.evaluation.results.read_results`).
    taus : sequence of float
        τ to show; each must be on the results' grid.

    Returns
    -------
    str
        A Markdown table, without a trailing newline.
    """
    index = _tau_index(results, taus)
    rows: list[list[Any]] = []
    for name, block in results["methods"].items():
        if "taus" in block:  # a row on a grid of its own (observers) stays on its page
            continue
        rows.append([name] + [_value(block["f1_give"][i]) for i in index])
    floor = _all_give_floor(results)
    if floor is not None:
        rows.append(["*all-give floor*"] + [_value(floor)] * len(index))
    return markdown_table(_tau_header(taus), rows)


# The live table's column groups: evaluate-online's modes and how the README names them.
ONLINE_MODES = (("window", "continuous"), ("event", "onsets given"))


def render_online_table(results: Mapping[str, Any]) -> str:
    """The README's live table: per method, at the threshold each fold chose on its
    training subjects, the share of requests detected (with its 95 % subject-bootstrap
    interval), the median lead and the false gives per minute, continuous and with onsets
    given; "—" where a method was not run in a mode.

    Parameters
    ----------
    results : dict
        The object of a `cttm evaluate-online` results.json (its ``online`` section).

    Returns
    -------
    str
        A Markdown table, without a trailing newline.

    Raises
    ------
    DataError
        Without an ``online`` section, or where a method's threshold was not chosen per
        fold (a table "at the nested threshold" would misname it).
    """
    online = results.get("online") if isinstance(results, Mapping) else None
    if not isinstance(online, Mapping) or not isinstance(online.get("methods"), Mapping):
        raise DataError("These results have no 'online' section with methods: the live "
                        "table is drawn from a `cttm evaluate-online` results.json.")
    header = ["at the nested threshold"] + [
        f"{label}: {column}" if i == 0 else column
        for _, label in ONLINE_MODES for i, column in
        enumerate(("detected", "lead", "false / min"))]
    rows: list[list[Any]] = []
    for name, modes in online["methods"].items():
        row: list[Any] = [name]
        for mode, _ in ONLINE_MODES:
            if mode not in modes:
                row += ["—"] * 3
                continue
            block = modes[mode]
            if block.get("threshold_choice") != "nested":
                raise DataError(
                    f"{name} ({mode}) was run at threshold choice "
                    f"{block.get('threshold_choice')!r}, not 'nested' (chosen per fold on "
                    "the training subjects): the live table shows nested thresholds only.")
            d = block["at_default"]
            lead = _value(d["median_lead_time_s"])
            row += [_value(d["detection_rate"], (d.get("ci") or {}).get("detection_rate")),
                    lead if lead == "—" else f"{lead} s", _value(d["false_per_min"])]
        rows.append(row)
    return markdown_table(header, rows)


def _dataset_label(results: Mapping[str, Any]) -> str:
    name = str(results["dataset"]["name"])
    return "simulator" if name.startswith("synthetic") else name


def render_overview(results: Sequence[Mapping[str, Any]],
                    methods: Sequence[str] = OVERVIEW_METHODS,
                    taus: Sequence[float] = OVERVIEW_TAUS) -> str:
    """The README's table across datasets: macro-F1 of `methods`, one column per dataset
    (the simulator, hri, watch, blink, then any other) and τ, "—" where a method was not
    run on a dataset.

    A method's value on a dataset comes from the first of `results` (in the order given)
    that holds it. Files of one dataset must come from one protocol (the same folds and
    seeds): where two of them hold prefix-lr, its macro-F1 must agree, or a DataError
    says which files differ.

    Returns
    -------
    str
        A Markdown table, without a trailing newline.
    """
    grouped: dict[str, list[Mapping[str, Any]]] = {}
    for res in results:
        grouped.setdefault(_dataset_label(res), []).append(res)
    first = ("simulator", "hri", "watch", "blink")
    by_dataset = {d: grouped[d] for d in sorted(
        grouped, key=lambda d: (first.index(d) if d in first else len(first), d))}
    header = ["method"] + [f"{d} τ={float(t):g}" for d in by_dataset for t in taus]
    for label, files in by_dataset.items():
        reference = [f for f in files if "prefix-lr" in f["methods"]]
        for other in reference[1:]:
            if other["methods"]["prefix-lr"]["macro_f1"] != \
                    reference[0]["methods"]["prefix-lr"]["macro_f1"]:
                raise DataError(f"Two results files of {label} disagree on prefix-lr: they "
                                "come from different folds or seeds and cannot share a "
                                "table.")
    rows: list[list[Any]] = []
    for method in methods:
        row: list[Any] = [method]
        for files in by_dataset.values():
            holder = next((f for f in files if method in f["methods"]), None)
            for t in taus:
                if holder is None:
                    row.append("—")
                    continue
                i = _tau_index(holder, [t])[0]
                block = holder["methods"][method]
                row.append(_value(block["macro_f1"][i]))
        rows.append(row)
    return markdown_table(header, rows)


def _dataset_spec(dataset: Mapping[str, Any]) -> str:
    """The DATASET argument that loads this dataset again, as far as results.json says.

    A recorded ``dataset.spec`` is taken as it is, but for hri's folder, which is the
    reader's own (``hri:PATH``). Otherwise the spec is rebuilt from the name: the public
    datasets by their names, a dataset folder by its source path, and the simulator by
    its number of subjects (the trials per subject are not recorded, so the default five
    are assumed).
    """
    if dataset.get("spec"):
        spec = str(dataset["spec"])
        return "hri:PATH" if spec.startswith("hri:") else spec
    name = str(dataset["name"])
    if name == "hri":
        return "hri:PATH"
    if name in _PUBLIC:
        return name
    if str(dataset.get("source", "")).startswith("cttm.data.synthetic"):
        n_subjects = int(dataset.get("n_subjects", 12))
        return "synthetic" if n_subjects == 12 else f"synthetic:{n_subjects}"
    return str(dataset.get("source") or name)


def _search_options(config: Mapping[str, Any]) -> list[str]:
    """--svm-search / --svm-neighbourhood where every searched estimator departed from
    its default in the same way (the one way the command line can say it)."""
    searches, climbs = set(), set()
    for params in config.get("estimators", {}).values():
        default = _DEFAULT_SEARCHES.get(params.get("class", ""))
        if default is None or "search" not in params:
            continue
        search = params["search"]
        if search != default[0]:
            searches.add(search)
        if search == "path" and params.get("neighbourhood", default[1]) != default[1]:
            climbs.add(int(params["neighbourhood"]))
    options: list[str] = []
    if len(searches) == 1:
        options += ["--svm-search", searches.pop()]
    if len(climbs) == 1:
        options += ["--svm-neighbourhood", str(climbs.pop())]
    return options


def reproduce_command(results: Mapping[str, Any]) -> str:
    """The `cttm evaluate` command line that reproduces a results object.

    Options are named only where the run departed from their defaults: the τ grid, the
    model and data seeds, the bootstrap's replicates and reference, repeats and the SVM
    searches. The output folder is left as DIR.
    """
    config = results.get("config", {})
    methods = config.get("methods") or list(results["methods"])
    words = ["cttm", "evaluate", _dataset_spec(results["dataset"]),
             "--methods", ",".join(m for m in methods if m != "human")]
    taus = [float(t) for t in config.get("taus", results["taus"])]
    if len(taus) != len(PAPER_TAUS) or not np.allclose(taus, PAPER_TAUS):
        words += ["--taus", ",".join(f"{t:g}" for t in taus)]
    if int(results.get("seed", 0)) != 0:
        words += ["--seed", str(int(results["seed"]))]
    if int(results.get("data_seed", 0)) != 0:
        words += ["--data-seed", str(int(results["data_seed"]))]
    boot = results.get("bootstrap")
    if boot is None:
        words += ["--n-boot", "0"]
    else:
        if int(boot.get("n_boot", DEFAULT_N_BOOT)) != DEFAULT_N_BOOT:
            words += ["--n-boot", str(int(boot["n_boot"]))]
        reference = boot.get("reference")
        if reference is not None and reference != DEFAULT_REFERENCE:
            words += ["--reference", str(reference)]
    if int(config.get("repeats", 1)) != 1:
        words += ["--repeats", str(int(config["repeats"]))]
    words += _search_options(config)
    return " ".join(words + ["--out", "DIR"])


def _describe(results: Mapping[str, Any]) -> list[str]:
    ds = results["dataset"]
    counts = ds.get("counts", {})
    protocol = ds.get("protocol", "leave-one-group-out")
    line = (f"{ds['n_events']} events ({counts.get('give', '?')} give / "
            f"{counts.get('keep', '?')} keep) from {ds.get('n_subjects', '?')} subjects or "
            f"groups, {ds.get('n_channels', '?')} channels at "
            f"{float(ds.get('sample_rate_hz', float('nan'))):g} Hz; {protocol}.")
    if ds.get("source"):
        line += f" Source: {ds['source']}"
        line += f" (licence: {ds['licence']})." if ds.get("licence") else "."
    out = [line]
    if ds.get("notes"):
        out += ["", f"Notes: {ds['notes']}"]
    versions = results.get("versions", {})
    seeds = f"model seed {results.get('seed', 0)}, data seed {results.get('data_seed', 0)}"
    out += ["", f"Produced by `{reproduce_command(results)}` ({seeds}; cttm "
                f"{versions.get('cttm', '?')}, Python {versions.get('python', '?')})."]
    boot = results.get("bootstrap")
    if boot:
        out += ["", f"Intervals: {float(boot['level']):.0%} percentile intervals of a "
                    f"{boot['unit']} bootstrap over the pooled predictions "
                    f"({boot['n_boot']} replicates of the {boot['n_units']} "
                    f"{boot['unit']}s, seed {boot['seed']})."]
    return out


def _differences(results: Mapping[str, Any], taus: Sequence[float]) -> list[str]:
    differences = results.get("differences")
    if not differences:
        return []
    reference = next(iter(differences.values()))["reference"]
    out = ["", f"### Paired differences to {reference}", "",
           f"Method − {reference} on the same bootstrap replicates [95 % interval]; P(>0) "
           "is the share of replicates in which the method is ahead.", ""]
    for metric, title in (("macro_f1", "macro-F1"), ("f1_give", "F1(give)")):
        rows = []
        for name, block in differences.items():
            d = block[metric]
            rows.append([name] + [_signed(v, lo, hi, p) for v, (lo, hi), p in zip(
                d["diff"], d["ci"], d["p_greater"], strict=True)])
        out += [f"**{title}**", "", markdown_table(_tau_header(taus), rows), ""]
    return out[:-1]


def _early_decisions(results: Mapping[str, Any]) -> list[str]:
    nested = results.get("early_decision_nested")
    if not nested:
        return []
    out = ["", "### Early decisions", "",
           "Each event decided at the first τ whose top class probability reaches the "
           "threshold, with the method's label there; the threshold chosen in each outer "
           "fold on its training subjects. Earliness = mean τ at decision; HM = harmonic "
           "mean of accuracy and 1 − earliness.", ""]
    rows = []
    for name, row in nested.items():
        ci = row.get("ci", {})
        thresholds = np.asarray(row.get("thresholds", []), dtype=float)
        chosen = "—" if thresholds.size == 0 else (
            f"{np.median(thresholds):.2f} ({thresholds.min():.2f}–{thresholds.max():.2f})")
        rows.append([name, chosen] + [_value(row[k], ci.get(k)) for k in (
            "accuracy", "f1_give", "earliness", "harmonic_mean")])
    out.append(markdown_table(["method", "threshold: median (range over folds)", "accuracy",
                               "F1(give)", "earliness", "HM"], rows))
    own = results.get("early_decision_own")
    if own:
        out += ["", "The early classifiers' own decisions (their own stopping rule):", ""]
        rows = [[name] + [_value(row[k], row.get("ci", {}).get(k)) for k in (
            "accuracy", "f1_give", "earliness", "harmonic_mean")] for name, row in own.items()]
        out.append(markdown_table(["method", "accuracy", "F1(give)", "earliness", "HM"], rows))
    return out


def _seconds(results: Mapping[str, Any]) -> list[str]:
    seconds = results.get("seconds", {})
    timed = [f"{name} {float(seconds[name]):.0f} s" for name in results["methods"]
             if name in seconds]
    if not timed:
        return []
    return ["", "Wall time of each method in this run (it depends on the machine; see "
                "[performance.md](performance.md)): " + ", ".join(timed) + "."]


def _leaders(results: Mapping[str, Any]) -> list[str]:
    """The method with the highest macro-F1 at each headline τ on the results' grid."""
    grid = [round(float(t), 9) for t in results["taus"]]
    cells = []
    for tau in HEADLINE_TAUS:
        if round(tau, 9) not in grid:
            continue
        i = grid.index(round(tau, 9))
        scores = {name: block["macro_f1"][i] for name, block in results["methods"].items()
                  if "taus" not in block and block["macro_f1"][i] is not None}
        if scores:
            best = max(scores, key=lambda name: scores[name])
            cells.append(f"τ = {tau:g} {best} ({scores[best]:.2f})")
    return ["", "Highest macro-F1: " + "; ".join(cells) + "."] if cells else []


def render_results(results: Mapping[str, Any], title: str) -> str:
    """One results object as a section of the results page, headed `title`."""
    taus = [float(t) for t in results["taus"]]
    parts = [f"## {title}", ""] + _describe(results) + _leaders(results)
    parts += ["", "### F1(give)", "", "F1 of the turn-giving class, pooled over the folds.",
              ""]
    rows = _metric_rows(results, "f1_give", taus)
    floor = _all_give_floor(results)
    if floor is not None:
        rows.append(["*all-give floor*"] + [_value(floor)] * len(taus))
    parts.append(markdown_table(_tau_header(taus), rows))
    parts += ["", "### macro-F1", "", "The mean of both classes' F1.", "",
              markdown_table(_tau_header(taus), _metric_rows(results, "macro_f1", taus))]
    parts += _differences(results, taus)
    parts += _early_decisions(results)
    parts += _seconds(results)
    return "\n".join(parts) + "\n"


def _anchor(heading: str) -> str:
    """The anchor a Markdown renderer (GitHub's rule) gives a heading."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def render_results_doc(results_files: Sequence[Path]) -> str:
    """The results page: one section per results.json, in the order given.

    Parameters
    ----------
    results_files : sequence of Path
        results.json files (`cttm evaluate` writes them); each section is headed by the
        dataset's name and the file's name.

    Returns
    -------
    str
        The Markdown page, ending in one newline.
    """
    if not results_files:
        raise DataError("No results.json files to render.")
    loaded = [(Path(p), read_results(p)) for p in results_files]
    titles = [f"{r['dataset']['name']} — {p.name}" for p, r in loaded]
    parts = ["# Results", "",
             "Every table on this page is rendered from the results.json files named in "
             "its heading (`cttm tables FILE… --out PAGE`); each section gives the command "
             "that reproduces its file. Simulated data (synthetic-surgery) are not the "
             "paper's recordings.", "", "Contents:", ""]
    parts += [f"- [{title}](#{_anchor(title)})" for title in titles]
    parts.append("")
    for (_, results), title in zip(loaded, titles, strict=True):
        parts.append(render_results(results, title))
    parts += [EARLIER_RUNS, "## The paper", "", PAPER_NOTE, ""]
    return "\n".join(parts)
