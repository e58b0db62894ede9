"""The human row: a study's answers scored with the methods' metrics and intervals.

Each answer is one prediction of one clip (event k at pause point τ) by one participant.
Per τ, the answers' pooled confusion matrix gives F1(give), macro-F1, balanced accuracy,
precision, recall and accuracy exactly as for a method (`cttm.evaluation.bootstrap`'s
`metrics_from_counts`, which matches `classification_metrics`). "Not sure" answers are left
out of these metrics by default and counted apart (`unsure`).

Intervals come from the subject bootstrap of the methods extended to the two sources of
variation a human row has: a replicate draws the participants with replacement and,
independently, the recorded subjects with replacement, and weights each answer by how
often its participant and its clip's subject were drawn (a crossed, two-way bootstrap;
docs/study.md). With a single participant (or subject) that side is not resampled.

Inter-rater agreement is Fleiss' κ over the clips judged by two or more participants,
with keep, give and not sure as its categories.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cttm.evaluation.bootstrap import (
    CI_METRICS,
    metrics_from_counts,
    percentile_interval,
    plan_bootstrap,
)
from cttm.evaluation.metrics import all_give_f1
from cttm.evaluation.results import environment_versions
from cttm.exceptions import ConfigError, DataError
from cttm.study.plan import StudyPlan, read_plan
from cttm.study.store import ANSWERS, AnswerStore

__all__ = ["HUMAN", "UNSURE_POLICIES", "answer_table", "crossed_bootstrap", "export_answers",
           "fleiss_kappa", "merge_human", "score_answers", "score_study"]

HUMAN = "human"  # the method name of the human row in results.json
UNSURE_POLICIES = ("exclude", "keep", "give")
# Browsers driven by a script (Playwright, Puppeteer, Selenium in headless mode) name
# themselves so in their user agent: such answers are labelled scripted, never human.
SCRIPTED_AGENTS = ("HeadlessChrome", "Headless", "PhantomJS")


def fleiss_kappa(counts: Any) -> float | None:
    """Fleiss' κ of an (items, categories) table of rating counts.

    Items may have different numbers of raters (each at least 2): P_i = (Σ_j n_ij² − n_i) /
    (n_i (n_i − 1)), p_j = Σ_i n_ij / Σ_i n_i, κ = (P̄ − P̄_e) / (1 − P̄_e) with P̄_e = Σ p_j²
    (Fleiss 1971, with per-item n_i). None when chance agreement is complete (every rating
    in one category) or no item has two ratings.

    >>> table = [[0, 0, 0, 0, 14], [0, 2, 6, 4, 2], [0, 0, 3, 5, 6], [0, 3, 9, 2, 0],
    ...          [2, 2, 8, 1, 1], [7, 7, 0, 0, 0], [3, 2, 6, 3, 0], [2, 5, 3, 2, 2],
    ...          [6, 5, 2, 1, 0], [0, 2, 2, 3, 7]]
    >>> round(fleiss_kappa(table), 3)  # Fleiss' worked example: 10 items, 14 raters
    0.21
    """
    n_ij = np.asarray(counts, dtype=np.float64)
    if n_ij.ndim != 2:
        raise DataError(f"Fleiss' κ needs an (items, categories) table. Got shape "
                        f"{n_ij.shape}.")
    n_i = n_ij.sum(axis=1)
    n_ij = n_ij[n_i >= 2]
    n_i = n_i[n_i >= 2]
    if n_i.size == 0:
        return None
    p_i = ((n_ij ** 2).sum(axis=1) - n_i) / (n_i * (n_i - 1))
    p_j = n_ij.sum(axis=0) / n_i.sum()
    p_e = float(np.sum(p_j ** 2))
    if p_e >= 1.0 - 1e-12:
        return None
    return float((p_i.mean() - p_e) / (1.0 - p_e))


def answer_table(plan: StudyPlan, answers: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Each stored answer joined with its clip (event, subject, label, τ) and participant."""
    subject_of = {p.code: p.subject for p in plan.participants}
    rows = []
    for a in answers:
        clip = plan.clip(a["clip"])
        label = "give" if clip.label == 1 else "keep"
        rows.append({
            "participant": a["participant"], "participant_subject": subject_of.get(
                a["participant"]) or "", "clip": clip.clip_id, "event": clip.event,
            "subject": clip.subject, "trial": clip.trial, "label": label, "tau": clip.tau,
            "n_shown": clip.n_shown, "n_samples": clip.n_samples, "position": a["position"],
            "answer": a["answer"], "correct": "" if a["answer"] == "unsure" else
            int(a["answer"] == label), "response_ms": a["response_ms"],
            "served_at": a["served_at"], "answered_at": a["answered_at"],
        })
    return rows


def crossed_bootstrap(participant: np.ndarray, subject: np.ndarray, tau_index: np.ndarray,
                      y_true: np.ndarray, y_pred: np.ndarray, n_taus: int, *,
                      n_boot: int = 2000, seed: int = 0) -> dict[str, np.ndarray]:
    """Every CI metric in every replicate of the participant × subject bootstrap.

    Parameters
    ----------
    participant, subject : ndarray of shape (n,)
        Participant code and recorded subject of each (scored) answer.
    tau_index : ndarray of shape (n,), int
        Index of each answer's τ in the grid of `n_taus`.
    y_true, y_pred : ndarray of shape (n,), int
        The clip's label and the answer (1 = give, 0 = keep).

    Returns
    -------
    dict
        metric -> (B, n_taus) replicates. Participants are drawn with seed `seed`,
        subjects with `seed + 1`.
    """
    p_units, p_idx = np.unique(participant.astype(str), return_inverse=True)
    s_units, s_idx = np.unique(subject.astype(str), return_inverse=True)
    cell = 2 * np.asarray(y_true, dtype=np.int64) + np.asarray(y_pred, dtype=np.int64)
    n_p, n_s = p_units.size, s_units.size
    index = ((p_idx * n_s + s_idx) * n_taus + tau_index) * 4 + cell
    counts = np.bincount(index, minlength=n_p * n_s * n_taus * 4).reshape(
        n_p, n_s, n_taus, 4).astype(np.float64)

    def weights(units: np.ndarray, unit_seed: int) -> np.ndarray:
        if units.size < 2:  # one participant (or subject): nothing to resample on that side
            return np.ones((n_boot, units.size))
        return plan_bootstrap(units, n_boot=n_boot, seed=unit_seed).weights

    w_p, w_s = weights(p_units, seed), weights(s_units, seed + 1)
    pooled = np.einsum("bp,bs,pstc->btc", w_p, w_s, counts, optimize=True)
    return metrics_from_counts(pooled)


def score_answers(plan: StudyPlan, answers: Sequence[Mapping[str, Any]], *,
                  agents: Sequence[str] = (), n_boot: int = 2000, seed: int | None = None,
                  unsure: str = "exclude", level: float = 0.95) -> dict[str, Any]:
    """The human block of results.json from a plan and its answers.

    Parameters
    ----------
    agents : sequence of str
        The user agents the answers came from; a headless browser marks the row scripted.
    n_boot : int
        Bootstrap replicates (≥ 1000; 0: no intervals).
    seed : int, optional
        Seed of the replicates (default: the plan's seed).
    unsure : {'exclude', 'keep', 'give'}
        What a "not sure" answer counts as in the metrics (default: left out).
    """
    if unsure not in UNSURE_POLICIES:
        raise ConfigError(f"The 'unsure' parameter must be one of "
                          f"{', '.join(UNSURE_POLICIES)}. Got {unsure!r}.")
    if n_boot and (isinstance(n_boot, bool) or not isinstance(n_boot, int) or n_boot < 1000):
        raise ConfigError(f"The 'n_boot' parameter must be 0 (no intervals) or an int >= "
                          f"1000. Got {n_boot!r}.")
    if not answers:
        raise DataError("The study has no answers yet; nothing to score.")
    rows = answer_table(plan, answers)
    taus = list(plan.taus)
    t_idx = np.array([taus.index(r["tau"]) for r in rows])
    label = np.array([1 if r["label"] == "give" else 0 for r in rows])
    given = np.array([r["answer"] for r in rows])
    is_unsure = given == "unsure"
    pred = np.where(given == "give", 1, 0)
    if unsure != "exclude":
        pred[is_unsure] = 1 if unsure == "give" else 0
    scored = ~is_unsure if unsure == "exclude" else np.ones(len(rows), dtype=bool)
    participant = np.array([r["participant"] for r in rows])
    subject = np.array([r["subject"] for r in rows])
    rt = np.array([r["response_ms"] for r in rows], dtype=np.float64)

    counts = np.zeros((len(taus), 4))
    np.add.at(counts, (t_idx[scored], 2 * label[scored] + pred[scored]), 1.0)
    point = metrics_from_counts(counts)
    block: dict[str, Any] = {"taus": [float(t) for t in taus]}
    has = counts.sum(axis=1) > 0
    for m in ("f1_give", "macro_f1", "balanced_accuracy", "precision", "recall", "accuracy"):
        block[m] = [float(v) if h else None for v, h in zip(point[m], has, strict=True)]
    block["confusion"] = [[[int(c[0]), int(c[1])], [int(c[2]), int(c[3])]] for c in counts]
    block["all_give_f1"] = all_give_f1(label[scored]) if scored.any() else 0.0
    # Per participant (the human counterpart of a method's folds): F1(give) mean ± sd.
    codes = sorted(set(participant.tolist()))
    per = np.full((len(codes), len(taus)), np.nan)
    for i, code in enumerate(codes):
        mine = scored & (participant == code)
        c = np.zeros((len(taus), 4))
        np.add.at(c, (t_idx[mine], 2 * label[mine] + pred[mine]), 1.0)
        f1 = metrics_from_counts(c)["f1_give"]
        per[i] = np.where(c.sum(axis=1) > 0, f1, np.nan)
    columns = [col[~np.isnan(col)] for col in per.T]
    block["f1_give_fold_mean"] = [float(v.mean()) if v.size else None for v in columns]
    block["f1_give_fold_sd"] = [float(v.std(ddof=1)) if v.size > 1 else 0.0 for v in columns]
    block["folds"] = [{"group": code, "n_test": int(np.sum(participant == code)),
                       "f1_give": [None if np.isnan(v) else float(v) for v in per[i]]}
                      for i, code in enumerate(codes)]
    if n_boot and scored.sum() > 0:
        boot_seed = plan.seed if seed is None else int(seed)
        reps = crossed_bootstrap(participant[scored], subject[scored], t_idx[scored],
                                 label[scored], pred[scored], len(taus), n_boot=n_boot,
                                 seed=boot_seed)
        block["ci"] = {m: [iv if h else None for iv, h in zip(
            percentile_interval(reps[m], level).T.tolist(), has, strict=True)]
            for m in CI_METRICS}
        block["bootstrap"] = {"n_boot": int(n_boot), "seed": boot_seed, "level": float(level),
                              "unit": "participants × recorded subjects",
                              "n_participants": len(codes),
                              "n_subjects": int(np.unique(subject[scored]).size),
                              "method": "percentile interval of a crossed bootstrap: "
                                        "participants and recorded subjects drawn with "
                                        "replacement, independently"}
    # Agreement: clips judged by at least two participants.
    clip_ids = sorted({r["clip"] for r in rows})
    table = np.zeros((len(clip_ids), len(ANSWERS)), dtype=np.int64)
    where = {c: i for i, c in enumerate(clip_ids)}
    for r in rows:
        table[where[r["clip"]], ANSWERS.index(r["answer"])] += 1
    clip_tau = np.array([taus.index(plan.clip(c).tau) for c in clip_ids])
    multi = table.sum(axis=1) >= 2
    block["fleiss_kappa"] = {
        "all": fleiss_kappa(table), "n_clips": int(multi.sum()),
        "categories": list(ANSWERS),
        "per_tau": [fleiss_kappa(table[clip_tau == t]) for t in range(len(taus))]}
    n_answers = np.bincount(t_idx, minlength=len(taus))
    n_unsure = np.bincount(t_idx[is_unsure], minlength=len(taus))
    block["n_answers"] = n_answers.tolist()
    block["n_unsure"] = n_unsure.tolist()
    block["unsure_policy"] = unsure
    block["response_ms"] = {
        "median": [float(np.median(rt[t_idx == t])) if n_answers[t] else None
                   for t in range(len(taus))],
        "q25": [float(np.percentile(rt[t_idx == t], 25)) if n_answers[t] else None
                for t in range(len(taus))],
        "q75": [float(np.percentile(rt[t_idx == t], 75)) if n_answers[t] else None
                for t in range(len(taus))],
        "all_median": float(np.median(rt))}
    planned = sum(len(p.clips) for p in plan.participants)
    scripted = any(any(s in agent for s in SCRIPTED_AGENTS) for agent in agents)
    block["observers"] = {
        "n_participants": len(codes), "n_planned_participants": len(plan.participants),
        "n_answers": len(rows), "n_planned_answers": planned, "complete": len(rows) == planned,
        "scripted": scripted}
    block["label"] = ("human (scripted: a headless browser, not human data)" if scripted
                      else "human observers")
    return block


def score_study(folder: str | Path, **options: Any) -> dict[str, Any]:
    """`score_answers` on a study folder (its plan and answers.sqlite)."""
    plan = read_plan(folder)
    with AnswerStore(folder, plan, create=False) as store:
        answers = store.answers()
        agents = [a["user_agent"] for a in answers] + [
            p["user_agent"] for p in store.participants()]
    return score_answers(plan, answers, agents=agents, **options)


def export_answers(folder: str | Path, path: str | Path) -> Path:
    """Every answer with its clip, as TSV (one row per answer)."""
    plan = read_plan(folder)
    with AnswerStore(folder, plan, create=False) as store:
        rows = answer_table(plan, store.answers())
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fields = ["participant", "participant_subject", "clip", "event", "subject", "trial",
              "label", "tau", "n_shown", "n_samples", "position", "answer", "correct",
              "response_ms", "served_at", "answered_at"]
    with path.open("w", encoding="utf-8", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields, delimiter="\t", lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    return path


def merge_human(plan: StudyPlan, human: Mapping[str, Any],
                results: Mapping[str, Any] | None = None, *,
                results_path: str = "results.json") -> dict[str, Any]:
    """A results object with the human row: `results` (from the same dataset) plus
    ``methods.human``, or a results object of the human row alone."""
    ds = plan.dataset
    if results is None:
        return {
            "dataset": {"name": ds["name"], "n_events": ds["n_events"],
                        "n_subjects": ds["n_subjects"], "counts": ds["counts"],
                        "n_channels": ds.get("n_channels"),
                        "sample_rate_hz": ds.get("sample_rate_hz"),
                        "source": ds.get("source", ""), "notes": ds.get("notes", ""),
                        "protocol": "observer study"},
            "taus": list(plan.taus), "methods": {HUMAN: dict(human)},
            "config": {"study": _study_config(plan)}, "seed": plan.seed,
            "versions": environment_versions(), "seconds": {}}
    theirs = results["dataset"]
    same = (theirs.get("name") == ds["name"] and theirs.get("n_events") == ds["n_events"]
            and theirs.get("counts") == ds["counts"])
    if not same:
        raise DataError(
            f"The study was drawn from dataset {ds['name']!r} ({ds['n_events']} events: "
            f"{ds['counts']['give']} give, {ds['counts']['keep']} keep) but {results_path} is "
            f"of {theirs.get('name')!r} ({theirs.get('n_events')} events: "
            f"{theirs.get('counts')}); the human row belongs beside methods evaluated on the "
            "same dataset. Nothing was written.")
    merged = dict(results)
    merged["methods"] = {k: v for k, v in results["methods"].items() if k != HUMAN}
    merged["methods"][HUMAN] = dict(human)
    merged["config"] = {**results.get("config", {}), "study": _study_config(plan)}
    return merged


def _study_config(plan: StudyPlan) -> dict[str, Any]:
    return {"taus": list(plan.taus), "seed": plan.seed,
            "n_participants": len(plan.participants), "n_clips": len(plan.clips),
            "events_per_participant": plan.events_per_participant,
            "raters_per_clip": plan.raters_per_clip, "stimulus": plan.stimulus["modes"],
            "dataset_fingerprint": plan.dataset.get("fingerprint"), "command": plan.command}
