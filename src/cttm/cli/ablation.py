"""The `cttm ablation` command: argument parsing over `cttm.ablation`.

Registered on the shared app of `cttm.cli._common` when `cttm.cli` imports this module.
No logic lives here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from cttm.cli._common import app, clean_errors, console, parse_taus, renamed_option

__all__ = ["ablation_command"]


@app.command("ablation", rich_help_panel="Evaluate")
@clean_errors
def ablation_command(
    datasets: Annotated[list[str] | None, typer.Argument(
        help="Datasets: 'synthetic', 'hri:PATH', 'watch', 'blink', a folder.")] = None,
    rows: Annotated[str | None, typer.Option(help="Comma-separated rows (default: all; "
                                                  "see docs/ablation.md).")] = None,
    taus: Annotated[str, typer.Option(help="Comma-separated τ.")] = "0.1,0.3,0.5,1.0",
    out: Annotated[Path, typer.Option("--out", help="Folder of the per-dataset JSON results.")]
    = Path("runs/ablation"),
    out_dir: Annotated[Path | None, typer.Option("--out-dir", hidden=True,
                                                 help="Old spelling of --out.")] = None,
    doc: Annotated[Path, typer.Option("--doc", help="Markdown table to (re)write from every "
                                                    "JSON in --out.")]
    = Path("docs/ablation.md"),
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
    n_jobs: Annotated[int, typer.Option("--n-jobs", help="Outer folds in parallel.")] = 2,
    n_boot: Annotated[int, typer.Option("--n-boot", help="Bootstrap replicates.")] = 2000,
) -> None:
    """Run the CTTM ablation rows on each dataset and write the table (docs/ablation.md).

    With no DATASETS, only rewrites the table from the JSON files already in --out.
    """
    from cttm.ablation import render_ablation, run_ablation

    out_dir = renamed_option(out, out_dir, new="--out", old="--out-dir",
                             default=Path("runs/ablation"))
    tau_values = parse_taus(taus, None)
    row_names = None if rows is None else [r.strip() for r in rows.split(",") if r.strip()]
    for spec in datasets or []:
        command = f"cttm ablation {spec} --taus {taus} --seed {seed} --n-boot {n_boot}" + (
            f" --rows {rows}" if rows else "")
        result = run_ablation(spec, out_dir=out_dir, rows=row_names, taus=tau_values,
                              seed=seed, n_jobs=n_jobs, n_boot=n_boot, command=command,
                              log=lambda m, s=spec: console.print(f"[dim]{s}: {m}[/]"))
        console.print(f"{result['dataset']}: {len(result['rows'])} rows in "
                      f"{result['seconds']['total']:.0f} s → {out_dir}/{result['slug']}.json")
    path = render_ablation(out_dir, doc)
    console.print(f"wrote {path}")
