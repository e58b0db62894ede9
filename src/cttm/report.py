"""report.md and the figures of an experiment: tables per τ, early decisions, timings."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cttm.data.events import EventSet
from cttm.evaluation.loso import EarlyEvaluation

__all__ = ["markdown_table", "write_figures", "write_report", "write_study_report"]

PAPER_NOTE = (
    "The paper reports CTTM F1(give) 0.68 at τ = 0.1 and 0.87 at τ = 0.5 (journal version: "
    "0.683, 0.852, 0.894 at τ = 0.1, 0.5, 1.0) on its private surgical recordings; those "
    "are other data, drawn as reference points only. Human observers (button-press on "
    "paused videos) were beaten by CTTM for τ < 0.4 and led it by about 0.05 F1 after; "
    "no dataset holds human performance: 'cttm study' runs that benchmark with observers "
    "(docs/study.md)."
)


def markdown_table(header: list[str], rows: list[list[Any]]) -> str:
    def fmt(v: Any) -> str:
        return f"{v:.3f}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def _with_interval(value: float, interval: list[float] | None) -> str | float:
    if interval is None:
        return float(value)
    return f"{value:.3f} [{interval[0]:.3f}, {interval[1]:.3f}]"


def _on_grid(block: dict[str, Any], values: list[Any], taus: list[float]) -> list[Any]:
    """A row's values on the table's τ: a row with a grid of its own (an observer study's)
    is matched by τ, and a τ it lacks, or has no value at (None), shows as a dash."""
    own = block.get("taus")
    if own is None:
        return list(values)
    by_tau = {round(float(t), 9): v for t, v in zip(own, values, strict=True)}
    return [by_tau.get(round(float(t), 9)) for t in taus]


def _cells(block: dict[str, Any], metric: str, taus: list[float]) -> list[Any]:
    values = _on_grid(block, block[metric], taus)
    ci = block.get("ci", {}).get(metric)
    intervals = None if ci is None else _on_grid(block, ci, taus)
    out: list[Any] = []
    for i, v in enumerate(values):
        if v is None:
            out.append("—")
        elif intervals is None or intervals[i] is None:
            out.append(float(v))
        else:
            out.append(_with_interval(v, intervals[i]))
    return out


def write_report(results: dict[str, Any], path: str | Path) -> Path:
    """A Markdown report of a results object."""
    path = Path(path)
    ds = results["dataset"]
    taus = results["taus"]
    methods = results["methods"]
    protocol = ds.get("protocol", "leave-one-group-out")
    title = "leave-one-subject-out" if protocol == "leave-one-group-out" else protocol
    parts = [f"# {ds['name']}: early turn-taking prediction, {title}", ""]
    parts.append(
        f"{ds['n_events']} events ({ds['counts']['give']} give, {ds['counts']['keep']} keep) "
        f"from {ds['n_subjects']} subjects/groups, {ds.get('n_channels', '?')} channels at "
        f"{ds.get('sample_rate_hz', '?')} Hz. Seed {results['seed']}."
    )
    if ds.get("source"):
        parts.append(f"\nSource: {ds['source']}" + (f" — licence: {ds['licence']}"
                                                    if ds.get("licence") else ""))
    if ds.get("notes"):
        parts.append(f"\nNote: {ds['notes']}")
    floor = next(iter(methods.values()))["all_give_f1"]
    boot = results.get("bootstrap")
    if boot:
        parts.append(
            f"\nIntervals: {boot['level']:.0%} percentile intervals of a {boot['unit']} "
            f"bootstrap over the pooled predictions ({boot['n_boot']} replicates of the "
            f"{boot['n_units']} {boot['unit']}s, seed {boot['seed']}).")
    for metric, title in (("f1_give", "F1 of the turn-giving class (pooled over folds)"),
                          ("macro_f1", "macro-F1"),
                          ("balanced_accuracy", "balanced accuracy")):
        parts += ["", f"## {title}", ""]
        header = ["method"] + [f"τ={t:g}" for t in taus]
        rows = [[name] + _cells(block, metric, taus) for name, block in methods.items()]
        if metric == "f1_give":
            rows.append(["all-give floor"] + [floor] * len(taus))
        parts.append(markdown_table(header, rows))
    if results.get("differences"):
        ref = boot["reference"]
        parts += ["", f"## Paired differences to {ref} (method − {ref})", "",
                  "Same bootstrap replicates for both methods; P(>0) is the share of "
                  "replicates in which the method is ahead.", ""]
        for metric, title in (("macro_f1", "macro-F1"), ("f1_give", "F1(give)")):
            parts += [f"**{title}**", ""]
            header = ["method"] + [f"τ={t:g}" for t in taus]
            rows = []
            for name, block in results["differences"].items():
                d = block[metric]
                rows.append([name] + [f"{v:+.3f} [{lo:+.3f}, {hi:+.3f}] P(>0)={p:.2f}"
                                      for v, (lo, hi), p in zip(d["diff"], d["ci"],
                                                                d["p_greater"], strict=True)])
            parts += [markdown_table(header, rows), ""]
    if results.get("repeats"):
        parts += ["", "## Spread over model seeds", ""]
        rep = results["repeats"]
        parts.append(f"Each method rerun with {len(rep['seeds'])} model seeds "
                     f"({', '.join(str(s) for s in rep['seeds'])}) on the same data and "
                     "folds: mean ± sd [min, max] of macro-F1.")
        parts.append("")
        header = ["method"] + [f"τ={t:g}" for t in taus]
        rows = [[name] + [f"{m:.3f} ± {s:.3f} [{lo:.3f}, {hi:.3f}]" for m, s, lo, hi in zip(
            b["macro_f1"]["mean"], b["macro_f1"]["sd"], b["macro_f1"]["min"],
            b["macro_f1"]["max"], strict=True)] for name, b in rep["methods"].items()]
        parts.append(markdown_table(header, rows))
    parts += ["", "## F1(give) per fold: mean ± sd", ""]
    header = ["method"] + [f"τ={t:g}" for t in taus]
    rows = [[name] + ["—" if m is None else f"{m:.3f} ± {s:.3f}" for m, s in zip(
        _on_grid(block, block["f1_give_fold_mean"], taus),
        _on_grid(block, block["f1_give_fold_sd"], taus), strict=True)]
            for name, block in methods.items()]
    parts.append(markdown_table(header, rows))
    if "human" in methods:
        parts += _human_section(methods["human"])
    if results.get("early_decision_nested"):
        parts += ["", "## Early decisions", "",
                  "An event is decided at the first τ whose top class probability reaches the "
                  "threshold (else at τ = 1), with the method's label at that τ. Earliness = "
                  "mean τ at decision; HM = harmonic mean of accuracy and 1 − earliness "
                  "(TEASER). The threshold is chosen in each outer fold on the training "
                  "subjects' out-of-sample predictions (the method's inner validation) and "
                  "applied unchanged to the held-out subject.", ""]
        rows = []
        for name, nested in results["early_decision_nested"].items():
            ci = nested.get("ci", {})
            thresholds = np.asarray(nested["thresholds"], dtype=float)
            rows.append([name, f"{np.median(thresholds):.2f} "
                               f"({thresholds.min():.2f}–{thresholds.max():.2f})"] + [
                _with_interval(nested[k], ci.get(k))
                for k in ("accuracy", "f1_give", "earliness", "harmonic_mean")])
        parts.append(markdown_table(["method", "threshold: median (range over folds)",
                                     "accuracy", "F1(give)", "earliness", "HM"], rows))
    if results.get("early_decision_own"):
        parts += ["", "### The early classifiers' own decisions", "",
                  "TEASER and the non-myopic classifier decide themselves when to stop (their "
                  "own rule, fitted on the training subjects); earliness = mean fraction of the "
                  "event observed at the decision. Their rows above are cttm's nested "
                  "decisions on the same methods' per-τ predictions.", ""]
        rows = []
        for name, own in results["early_decision_own"].items():
            ci = own.get("ci", {})
            rows.append([name] + [_with_interval(own[k], ci.get(k)) for k in (
                "accuracy", "f1_give", "earliness", "harmonic_mean")])
        parts.append(markdown_table(["method", "accuracy", "F1(give)", "earliness", "HM"],
                                    rows))
    if results.get("early_decision"):
        parts += ["", "### Threshold sweep on the test predictions (a curve, not a choice)", "",
                  "HM of accuracy and 1 − earliness at every threshold, on the pooled "
                  "held-out predictions. Picking the best column here would choose on the "
                  "scored events; the table above does not.", ""]
        first = next(iter(results["early_decision"].values()))
        header = ["method"] + [f"{row['threshold']:.2f}" for row in first]
        rows = [[name] + [f"{row['harmonic_mean']:.3f}" for row in sweep]
                for name, sweep in results["early_decision"].items()]
        parts.append(markdown_table(header, rows))
    cttm = methods.get("cttm")
    if cttm and cttm.get("folds") and cttm["folds"][0].get("info"):
        info = cttm["folds"][0]["info"]
        parts += ["", f"## Selected encodings (fold 1, held-out {cttm['folds'][0]['group']})",
                  ""]
        parts.append(markdown_table(["rank", "encoding", "χ²"], [
            [i + 1, n, info["chi2"].get(n, float("nan"))]
            for i, n in enumerate(info["selected_features"])]))
    parts += ["", "## Time", ""]
    parts.append(markdown_table(["stage", "seconds"],
                                [[k, float(v)] for k, v in results["seconds"].items()]))
    figs = results.get("figures") or {}
    if figs:
        parts += ["", "## Figures", ""]
        parts += [f"![{k}]({Path(v).name})" for k, v in figs.items()]
    parts += ["", "## The paper", "", PAPER_NOTE, ""]
    path.write_text("\n".join(parts), encoding="utf-8")
    return path


def _human_section(block: dict[str, Any]) -> list[str]:
    """The observer study's own table: answers, "not sure", agreement, response times."""
    obs = block.get("observers", {})
    kappa = block.get("fleiss_kappa", {})
    rt = block.get("response_ms", {})
    boot = block.get("bootstrap")
    parts = ["", "## Human observers (cttm study)", ""]
    if obs.get("scripted"):
        parts += ["**These answers came from a scripted, headless browser: they demonstrate "
                  "the tool and are not human data.**", ""]
    parts.append(
        f"{obs.get('n_answers', '?')} answers of {obs.get('n_participants', '?')} participants "
        f"({obs.get('n_planned_answers', '?')} planned"
        f"{', complete' if obs.get('complete') else ', not complete'}). "
        f"In the tables above the row 'human' pools every answer per τ; per fold means per "
        f"participant. \"Not sure\" answers: {block.get('unsure_policy', 'exclude')}d"
        f"{' from the metrics' if block.get('unsure_policy') == 'exclude' else ''}. "
        + (f"Intervals: {boot['level']:.0%} percentile intervals of a bootstrap over "
           f"{boot['unit']} ({boot['n_boot']} replicates, seed {boot['seed']})."
           if boot else ""))
    k_all = kappa.get("all")
    parts.append(f"\nFleiss' κ (keep, give, not sure) over the {kappa.get('n_clips', 0)} clips "
                 f"judged by two or more participants: "
                 f"{'—' if k_all is None else f'{k_all:.3f}'}.")
    parts.append("")
    header = ["τ"] + [f"{t:g}" for t in block["taus"]]

    def fmt(values: list[Any], pattern: str = "{:.3f}") -> list[str]:
        return ["—" if v is None else pattern.format(v) for v in values]

    rows = [["answers"] + [str(n) for n in block.get("n_answers", [])],
            ["not sure"] + [str(n) for n in block.get("n_unsure", [])],
            ["Fleiss' κ"] + fmt(kappa.get("per_tau", [])),
            ["response ms: median"] + fmt(rt.get("median", []), "{:.0f}"),
            ["response ms: 25–75 %"] + [
                "—" if a is None else f"{a:.0f}–{b:.0f}"
                for a, b in zip(rt.get("q25", []), rt.get("q75", []), strict=True)]]
    parts.append(markdown_table(header, rows))
    return parts


def write_study_report(results: dict[str, Any], out_dir: str | Path) -> dict[str, str]:
    """results.json, report.md and the F1(τ) figure of a results object that holds the
    human row of an observer study (`cttm.study.score.merge_human`)."""
    from cttm.evaluation.results import write_results
    from cttm.plots import plot_f1_curves

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figure = out / "f1_curve.png"
    plot_f1_curves(results, metrics=("f1_give", "macro_f1"), out=figure)
    results["figures"] = {"f1_curve": str(figure)}
    paths = {"results": str(write_results(out / "results.json", results)),
             "report": str(write_report(results, out / "report.md")), "figure": str(figure)}
    return paths


def write_figures(results: dict[str, Any], evaluations: dict[str, EarlyEvaluation],
                  events: EventSet, out_dir: Path) -> dict[str, str]:
    """F1(τ) curve(s), and for CTTM the firing maps of 6 keep / 6 give events and an NHNF."""
    from cttm.plots import plot_f1_curves, plot_firing_maps_grid, plot_nhnf_over_raster

    paths: dict[str, str] = {}
    plot_f1_curves(results, metrics=("f1_give", "macro_f1"), out=out_dir / "f1_curve.png")
    paths["f1_curve"] = str(out_dir / "f1_curve.png")
    cttm = evaluations.get("cttm")
    if cttm is not None and cttm.folds[-1].estimator is not None:
        model = cttm.folds[-1].estimator
        test = cttm.folds[-1].test_index
        rng = np.random.default_rng(results["seed"])
        picks = []
        for label in (0, 1):
            idx = test[events.y[test] == label]
            picks += sorted(rng.choice(idx, size=min(6, idx.size), replace=False).tolist())
        X = [events.X[i] for i in picks]
        batch = model.responses(X, feature=0)
        labels = events.y[picks]
        name = model.feature_extractor_.selected_names_[0]
        rasters = [batch[r] for r in range(len(batch))]
        input_end = [5.0 * len(events.X[i]) for i in picks]
        keep = [r for r, lab in zip(rasters, labels, strict=True) if lab == 0]
        give = [r for r, lab in zip(rasters, labels, strict=True) if lab == 1]
        ends = [e for e, lab in zip(input_end, labels, strict=True) if lab == 0] + \
            [e for e, lab in zip(input_end, labels, strict=True) if lab == 1]
        fig = plot_firing_maps_grid(
            keep, give, input_end_ms=ends,
            suptitle=f"Network of {name}, held-out subject {cttm.folds[-1].group}: "
                     "keep (top), give (bottom)")
        fig.savefig(out_dir / "firing_maps.png", dpi=90)
        paths["firing_maps"] = str(out_dir / "firing_maps.png")
        r = int(np.flatnonzero(labels == 1)[0]) if np.any(labels == 1) else 0
        plot_nhnf_over_raster(batch.spikes_of(r), int(batch.durations_ms[r]),
                              n_neurons=batch.n_neurons, n_bins=model.bank_.descriptor.n_bins,
                              title=f"give event, network of {name}", out=out_dir / "nhnf.png")
        paths["nhnf"] = str(out_dir / "nhnf.png")
    return paths
