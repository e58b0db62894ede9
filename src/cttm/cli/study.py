"""`cttm study ...`: the observer study (create, serve, close, score), over `cttm.study`.

Registered on the shared app of `cttm.cli._common` when `cttm.cli` imports this module.
No logic lives here; see docs/study.md.
"""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Annotated

import typer

from cttm.cli._common import (
    app,
    clean_errors,
    console,
    err_console,
    output_path,
    parse_taus,
)
from cttm.config import PAPER_TAUS

__all__ = ["study_app"]

study_app = typer.Typer(
    name="study",
    help="The observer study (the paper's human benchmark): create a plan, serve it as a "
         "local web page, score the answers beside the methods. See docs/study.md.",
    no_args_is_help=True,
)
app.add_typer(study_app, name="study", rich_help_panel="Study")

FORCE_HELP = "Write even if the output exists (files of the same name are replaced)."


@study_app.command("create")
@clean_errors
def create_command(
    dataset: Annotated[str, typer.Argument(
        help="Dataset: 'synthetic' or 'synthetic:SxT' (the simulator), a dataset folder, "
             "'hri:PATH', 'watch', 'blink'.")],
    out: Annotated[Path, typer.Option("--out", help="Study folder to write.")],
    participants: Annotated[int, typer.Option(
        "--participants", help="Number of participants (codes P01, P02, …).")] = 12,
    events_per_participant: Annotated[int, typer.Option(
        "--events-per-participant", help="Clips each participant judges.")] = 40,
    raters_per_clip: Annotated[int, typer.Option(
        "--raters-per-clip", help="Participants judging each clip (for Fleiss' κ).")] = 3,
    taus: Annotated[str | None, typer.Option(
        help="Comma-separated pause points τ (default 0.1,…,1.0).")] = None,
    seed: Annotated[int, typer.Option(help="Seed of the draw and the orders.")] = 0,
    data_seed: Annotated[int, typer.Option(
        "--data-seed", help="Seed of the simulated dataset (for 'synthetic').")] = 0,
    participant_map: Annotated[Path | None, typer.Option(
        "--participant-map",
        help="TSV with columns participant and subject: the participant codes, and which "
             "recorded subject each participant is (empty if none); nobody judges their "
             "own recordings.")] = None,
    channels: Annotated[str | None, typer.Option(
        help="Comma-separated channels drawn as traces (default: the simulator's cue "
             "channels, else the first six).")] = None,
    break_every: Annotated[int, typer.Option(
        "--break-every", help="Offer a break after this many clips (0: none).")] = 20,
    playback_rate: Annotated[float, typer.Option(
        "--playback-rate", help="Playback speed: 1 = real time, 0.5 = half speed.")] = 1.0,
    instructions: Annotated[Path | None, typer.Option(
        help="Text file of the instructions shown first (default: the text in "
             "docs/study.md).")] = None,
    consent: Annotated[Path | None, typer.Option(
        help="Text file of the consent text (default: the text in docs/study.md).")] = None,
    force: Annotated[bool, typer.Option("--force", help=FORCE_HELP)] = False,
) -> None:
    """Draw the clips and assign them to participants; writes plan.json and stimuli.json."""
    output_path(out, force=force)
    from cttm.experiment import resolve_dataset
    from cttm.study.plan import (
        DEFAULT_CONSENT,
        DEFAULT_INSTRUCTIONS,
        create_study,
        read_participant_map,
    )

    mapping = read_participant_map(participant_map) if participant_map is not None else None
    tau_values = parse_taus(taus, PAPER_TAUS)
    info = resolve_dataset(dataset, seed=data_seed)
    folder = Path(dataset) if Path(dataset).is_dir() else None
    plan = create_study(
        out, info.events, dataset={"name": info.name, "spec": dataset, "data_seed": data_seed,
                                   "source": info.source, "notes": info.notes},
        dataset_folder=folder, n_participants=participants,
        events_per_participant=events_per_participant, raters_per_clip=raters_per_clip,
        taus=tau_values, seed=seed, participant_subjects=mapping, break_every=break_every,
        playback_rate=playback_rate,
        channels=None if channels is None else [c.strip() for c in channels.split(",")
                                                if c.strip()],
        instructions=_text(instructions, DEFAULT_INSTRUCTIONS),
        consent=_text(consent, DEFAULT_CONSENT),
        command=shlex.join(
            ["cttm", "study", "create", dataset, "--out", str(out), "--participants",
             str(participants), "--events-per-participant", str(events_per_participant),
             "--raters-per-clip", str(raters_per_clip), "--taus", ",".join(
                 f"{t:g}" for t in tau_values), "--seed", str(seed), "--data-seed",
             str(data_seed), "--break-every", str(break_every), "--playback-rate",
             f"{playback_rate:g}"]
            + ([] if participant_map is None else ["--participant-map", str(participant_map)])
            + ([] if channels is None else ["--channels", channels])))
    per_tau = {t: sum(c.tau == t for c in plan.clips) * plan.raters_per_clip
               for t in plan.taus}
    console.print(f"{out}: {len(plan.clips)} clips of {info.name} for "
                  f"{len(plan.participants)} participants × {plan.events_per_participant} "
                  f"(each clip judged by {plan.raters_per_clip}); shown as "
                  f"{', '.join(plan.stimulus['modes'])}; seed {plan.seed}.")
    console.print("answers per τ: " + ", ".join(f"{t:g}: {n}" for t, n in per_tau.items()))
    console.print("participant codes: " + ", ".join(p.code for p in plan.participants))


@study_app.command("serve")
@clean_errors
def serve_command(
    study: Annotated[Path, typer.Argument(help="Study folder (from 'cttm study create').")],
    host: Annotated[str, typer.Option(
        help="Address to listen on. The default serves this machine only; any other "
             "address lets other machines reach the page.")] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="Port to listen on.")] = 8765,
) -> None:
    """Serve the study as a local web page until Ctrl-C; answers go to answers.sqlite."""
    from cttm.study.web import is_loopback, serve

    if not is_loopback(host):
        err_console.print(f"note: listening on {host}: other machines on the network can "
                          "reach the study page.", highlight=False)
    serve(study, host=host, port=port, on_ready=lambda url: console.print(
        f"Study {study} at {url} (Ctrl-C stops; answers are saved as they are given)."))


@study_app.command("score")
@clean_errors
def score_command(
    study: Annotated[Path, typer.Argument(help="Study folder.")],
    out: Annotated[Path, typer.Option("--out", help="Folder for results.json, report.md, "
                                                     "f1_curve.png and answers.tsv.")],
    results: Annotated[Path | None, typer.Option(
        help="results.json of the methods on the same dataset (e.g. runs/demo/results.json): "
             "the human row is added beside them.")] = None,
    n_boot: Annotated[int, typer.Option("--n-boot", help="Bootstrap replicates (≥ 1000; 0: "
                                                         "no intervals).")] = 2000,
    seed: Annotated[int | None, typer.Option(
        help="Seed of the bootstrap (default: the plan's seed).")] = None,
    unsure: Annotated[str, typer.Option(
        help="What a 'not sure' answer counts as: 'exclude' (left out of the metrics, "
             "counted apart), 'keep' or 'give'.")] = "exclude",
    force: Annotated[bool, typer.Option("--force", help=FORCE_HELP)] = False,
) -> None:
    """Score the answers: the human row (F1(give), macro-F1, accuracy per τ with a
    participant × subject bootstrap, Fleiss' κ, response times) beside the methods."""
    output_path(out, force=force)
    from rich.table import Table

    from cttm.evaluation.results import read_results
    from cttm.report import write_study_report
    from cttm.study.plan import read_plan
    from cttm.study.score import export_answers, merge_human, score_study

    plan = read_plan(study)
    previous = read_results(results) if results is not None else None
    human = score_study(study, n_boot=n_boot, seed=seed, unsure=unsure)
    merged = merge_human(plan, human, previous, results_path=str(results))
    paths = write_study_report(merged, out)
    tsv = export_answers(study, out / "answers.tsv")
    table = Table(title=f"{human['label']}: {human['observers']['n_answers']} answers of "
                        f"{human['observers']['n_participants']} participants")
    table.add_column("τ", justify="right")
    for name in ("answers", "not sure", "F1(give)", "macro-F1", "accuracy", "Fleiss' κ",
                 "median ms"):
        table.add_column(name, justify="right")

    def num(v: float | None, pattern: str = "{:.3f}") -> str:
        return "—" if v is None else pattern.format(v)

    for i, tau in enumerate(human["taus"]):
        table.add_row(f"{tau:g}", str(human["n_answers"][i]), str(human["n_unsure"][i]),
                      num(human["f1_give"][i]), num(human["macro_f1"][i]),
                      num(human["accuracy"][i]), num(human["fleiss_kappa"]["per_tau"][i]),
                      num(human["response_ms"]["median"][i], "{:.0f}"))
    console.print(table)
    if human["observers"]["scripted"]:
        console.print("[bold]These answers came from a headless browser (a script): they are "
                      "labelled scripted, not human data.[/]")
    console.print(f"wrote {paths['results']}, {paths['report']}, {paths['figure']}, {tsv}")


@study_app.command("status")
@clean_errors
def status_command(
    study: Annotated[Path, typer.Argument(help="Study folder.")],
) -> None:
    """Show each participant's progress."""
    from rich.table import Table

    from cttm.study.plan import read_plan
    from cttm.study.store import AnswerStore

    plan = read_plan(study)
    with AnswerStore(study, plan, create=False) as store:
        table = Table(title=f"{study}: {plan.dataset['name']}"
                            f"{' (closed ' + store.closed_at + ')' if store.closed_at else ''}")
        for name in ("participant", "subject", "answered", "of"):
            table.add_column(name, justify="left" if name != "answered" else "right")
        for p in plan.participants:
            state = store.progress(p.code)
            table.add_row(p.code, p.subject or "", str(state["answered"]), str(state["total"]))
    console.print(table)


def _text(path: Path | None, default: str) -> str:
    from cttm.exceptions import ConfigError

    if path is None:
        return default
    try:
        text = path.read_text(encoding="utf-8").strip()
    except OSError as exc:
        raise ConfigError(f"{path}: {exc.strerror or exc}.") from None
    if not text:
        raise ConfigError(f"{path} is empty.")
    return text


@study_app.command("close")
@clean_errors
def close_command(
    study: Annotated[Path, typer.Argument(help="Study folder.")],
    reopen: Annotated[bool, typer.Option("--reopen", help="Reopen a closed study.")] = False,
) -> None:
    """Close a study: the page then takes no more answers (answers given are kept)."""
    from cttm.study.plan import read_plan
    from cttm.study.store import AnswerStore

    plan = read_plan(study)
    with AnswerStore(study, plan, create=False) as store:
        if reopen:
            store.reopen_study()
            console.print(f"{study}: reopened.")
        else:
            console.print(f"{study}: closed at {store.close_study()}; "
                          f"{len(store.answers())} answers kept.")
