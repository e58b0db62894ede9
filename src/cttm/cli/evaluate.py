"""The Evaluate panel of `cttm`: evaluate, demo, tables, compare.

Each command parses its arguments and calls `cttm.experiment` / `cttm.report`; no logic
lives here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from cttm.cli._common import (
    SCHEDULER_HELP,
    SVM_NEIGHBOURHOOD_HELP,
    SVM_SEARCH_HELP,
    ForceOption,
    app,
    clean_errors,
    console,
    output_path,
    parse_taus,
    progress_bar,
    renamed_option,
)
from cttm.config import PAPER_TAUS
from cttm.models.registry import method_names

METHODS_HELP = ("Comma-separated: " + ",".join(method_names(role="paper")) + " (the paper's), "
                + ",".join(method_names(role="floor") + method_names(role="variant"))
                + " (ours), " + ",".join(method_names(role="anchor"))
                + " (the field's anchors; minirocket and teaser need `make anchors`).")


def _available_methods() -> list[str]:
    """The demo's methods (the registry's `in_demo` rows) whose estimator imports here; the
    anchors need an environment of their own and run only when named."""
    from cttm.models.registry import estimator_class, method_names

    found = []
    for name in method_names(in_demo=True):
        try:
            estimator_class(name)
        except ImportError:
            continue
        found.append(name)
    return found


def _results_table(results: dict[str, Any]) -> Table:
    taus = results["taus"]
    table = Table(title=f"F1(give) by τ — {results['dataset']['name']}")
    table.add_column("method")
    for t in taus:
        table.add_column(f"{t:g}", justify="right")
    for name, block in results["methods"].items():
        table.add_row(name, *[f"{v:.3f}" for v in block["f1_give"]])
    floor = next(iter(results["methods"].values()))["all_give_f1"]
    table.add_row("[dim]all-give[/]", *[f"[dim]{floor:.3f}[/]"] * len(taus))
    return table


def _evaluate(dataset: str, methods: list[str], out: Path, taus: tuple[float, ...], seed: int,
              n_jobs: int, figures: bool = True, **options: Any) -> dict[str, Any]:
    from cttm._validation import check_taus
    from cttm.experiment import check_experiment_options, run_experiment

    check_taus(taus)
    check_experiment_options(methods=methods, n_jobs=n_jobs, **{
        k: v for k, v in options.items()
        if k in ("n_boot", "repeats", "nan_policy", "svm_search", "svm_neighbourhood")})

    with progress_bar() as bar:
        tasks: dict[str, Any] = {}
        stages: dict[tuple[str, str], Any] = {}

        def on_fold(method: str, done: int, total: int) -> None:
            if method not in tasks:
                tasks[method] = bar.add_task(f"{method}: folds", total=total)
            bar.update(tasks[method], completed=done, total=total)

        def on_stage(method: str, stage: str, done: int, total: int) -> None:
            key = (method, stage)
            if key not in stages:
                stages[key] = bar.add_task(f"  {method}: {stage}", total=total)
            bar.update(stages[key], completed=done, total=total)

        for m in methods:
            on_fold(m, 0, 1)
        results = run_experiment(dataset, methods=methods, out=out, taus=taus, seed=seed,
                                 n_jobs=n_jobs, figures=figures, on_fold=on_fold,
                                 on_stage=on_stage if n_jobs == 1 else None, **options)
    console.print(_results_table(results))
    secs = results["seconds"]
    console.print("time (s): " + ", ".join(f"{k} {v:.1f}" for k, v in secs.items()))
    console.print(f"wrote {out / 'results.json'}, {out / 'report.md'} and figures")
    return results


@app.command(rich_help_panel="Evaluate")
@clean_errors
def evaluate(
    dataset: Annotated[str, typer.Argument(help="'synthetic', a dataset folder, 'hri:PATH', "
                                                "'watch' or 'blink'.")],
    methods: Annotated[str, typer.Option("--methods", help=METHODS_HELP)] = "cttm",
    method: Annotated[str | None, typer.Option("--method", hidden=True,
                                               help="Another spelling of --methods.")] = None,
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("runs/evaluate"),
    taus: Annotated[str | None, typer.Option(help="Comma-separated τ (default 0.1..1.0).")]
    = None,
    seed: Annotated[int, typer.Option(help="Model seed (every method's random_state).")] = 0,
    data_seed: Annotated[int, typer.Option("--data-seed", help="Seed of the simulated data "
                                                               "when DATASET is 'synthetic'.")]
    = 0,
    n_jobs: Annotated[int, typer.Option("--n-jobs", help="Folds in parallel (-1: all "
                                                         "cores; 1 shows per-stage bars).")]
    = -1,
    figures: Annotated[bool, typer.Option(help="Write figures.")] = True,
    n_boot: Annotated[int, typer.Option("--n-boot", help="Subject-bootstrap replicates of "
                                                         "the 95 % intervals (0: none).")]
    = 2000,
    reference: Annotated[str, typer.Option(help="Method the paired differences are taken "
                                                "against.")] = "prefix-lr",
    repeats: Annotated[int, typer.Option(help="Rerun each method with K model seeds and "
                                              "report the spread.")] = 1,
    scheduler: Annotated[str | None, typer.Option(help=SCHEDULER_HELP)] = None,
    nan_policy: Annotated[str, typer.Option(
        "--nan-policy", help="'raise' on a non-finite sample, or 'interpolate' it.")] = "raise",
    svm_search: Annotated[str | None, typer.Option("--svm-search", help=SVM_SEARCH_HELP)]
    = None,
    svm_neighbourhood: Annotated[int | None, typer.Option(
        "--svm-neighbourhood", help=SVM_NEIGHBOURHOOD_HELP)] = None,
    force: ForceOption = False,
) -> None:
    """Leave-one-subject-out early evaluation: results.json, report.md and figures."""
    from cttm.exceptions import ConfigError
    from cttm.experiment import METHODS

    methods = renamed_option(methods, method, new="--methods", old="--method", default="cttm")
    names = [m.strip() for m in methods.split(",") if m.strip()]
    if not names:
        raise ConfigError(f"--methods names no method. Got {methods!r}; give one or more of "
                          f"{','.join(METHODS)}.")
    parsed_taus = parse_taus(taus, PAPER_TAUS)
    output_path(out, force=force)
    _evaluate(dataset, names, out, parsed_taus, seed, n_jobs, figures, n_boot=n_boot,
              reference=reference, repeats=repeats, data_seed=data_seed,
              scheduler=scheduler, nan_policy=nan_policy, svm_search=svm_search,
              svm_neighbourhood=svm_neighbourhood)


@app.command(rich_help_panel="Evaluate")
@clean_errors
def demo(
    out: Annotated[Path, typer.Option("--out", help="Output folder.")] = Path("runs/demo"),
    seed: Annotated[int, typer.Option(help="Model seed (every method's random_state).")] = 0,
    data_seed: Annotated[int, typer.Option("--data-seed", help="Seed of the simulated data.")]
    = 0,
    n_jobs: Annotated[int, typer.Option("--n-jobs", help="Folds in parallel.")] = -1,
    svm_search: Annotated[str | None, typer.Option("--svm-search", help=SVM_SEARCH_HELP)]
    = None,
    scheduler: Annotated[str | None, typer.Option(help=SCHEDULER_HELP)] = None,
    svm_neighbourhood: Annotated[int | None, typer.Option(
        "--svm-neighbourhood", help=SVM_NEIGHBOURHOOD_HELP)] = None,
    force: ForceOption = False,
) -> None:
    """The main job: every method, leave-one-subject-out, on the built-in simulated dataset.

    The field's anchors (minirocket, teaser, nonmyopic) are left out: they run when named,
    `cttm evaluate synthetic --methods minirocket,teaser,nonmyopic`.
    """
    output_path(out, force=force)
    _evaluate("synthetic", _available_methods(), out, PAPER_TAUS, seed, n_jobs,
              data_seed=data_seed, svm_search=svm_search, scheduler=scheduler,
              svm_neighbourhood=svm_neighbourhood)




@app.command("tables", rich_help_panel="Evaluate")
@clean_errors
def tables_command(
    results: Annotated[list[Path], typer.Argument(help="results.json files (`cttm evaluate` "
                                                       "writes them), in page order.")],
    out: Annotated[Path, typer.Option("--out", help="Markdown page to write.")]
    = Path("docs/results.md"),
) -> None:
    """Render results.json files as one Markdown page of tables (docs/results.md)."""
    from cttm.results_doc import render_results_doc

    output_path(out, force=True, kind="file")
    text = render_results_doc(results)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    console.print(f"wrote {out} ({len(results)} results files)")


@app.command("compare", rich_help_panel="Evaluate")
@clean_errors
def compare_command(
    results: Annotated[list[Path], typer.Argument(
        help="results.json files of the same dataset and folds (`cttm evaluate` runs).")],
    reference: Annotated[str, typer.Option("--reference", help="The method every other "
                                                               "one is paired with.")],
    methods: Annotated[str | None, typer.Option(
        "--methods", help="Comma-separated methods to pair (default: all but the "
                          "reference).")] = None,
    metric: Annotated[str, typer.Option(help="Metric of the table and figure.")]
    = "macro_f1",
    n_boot: Annotated[int | None, typer.Option(
        help="Subject-bootstrap replicates (default: the reference file's).")] = None,
    seed: Annotated[int | None, typer.Option(
        help="Seed of the replicates (default: the reference file's).")] = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Also write the differences (JSON) and, beside it, a figure (.png).")]
    = None,
    force: ForceOption = False,
) -> None:
    """Paired subject-bootstrap differences between methods of different results files.

    Runs of the same dataset, folds and seed test the same events, so their per-subject
    counts pair exactly as if the methods had been evaluated together: the replicates are
    those one `cttm evaluate` of all of them would draw.
    """
    from cttm.evaluation.bootstrap import CI_METRICS
    from cttm.evaluation.results import pair_many, read_results, write_results
    from cttm.exceptions import ConfigError

    if metric not in CI_METRICS:
        raise ConfigError(f"--metric must be one of {', '.join(CI_METRICS)}. Got {metric!r}.")
    if out is not None:
        output_path(out, force=force, kind="file")
    files = [(str(p), read_results(p)) for p in results]
    wanted = None if methods is None else [m.strip() for m in methods.split(",") if m.strip()]
    pairs = pair_many(files, reference, methods=wanted, n_boot=n_boot, seed=seed)
    first = next(iter(pairs["differences"].values()), None)
    boot = f"B = {first['n_boot']}, seed {first['seed']}" if first else "nothing to pair"
    table = Table(title=f"{metric}: method − {reference}, paired subject bootstrap ({boot})")
    table.add_column("method")
    for t in pairs["taus"]:
        table.add_column(f"τ={t:g}", justify="right")
    for name, block in pairs["differences"].items():
        cells = [f"{d:+.3f} [{lo:+.3f}, {hi:+.3f}]"
                 for d, (lo, hi) in zip(block[metric]["diff"], block[metric]["ci"],
                                        strict=True)]
        table.add_row(name, *cells)
    console.print(table)
    for name, path in pairs["files"].items():
        console.print(f"[dim]{name}: {path}[/]")
    if out is not None:
        from cttm.plots import plot_paired_differences

        write_results(out, pairs)
        figure = out.with_suffix(".png")
        plot_paired_differences(pairs, metric=metric, out=figure,
                                title=f"paired differences to {reference}")
        console.print(f"wrote {out} and {figure}")
