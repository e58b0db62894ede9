"""The human row: the methods' metrics from the answers, a crossed bootstrap, Fleiss' κ."""

import csv
import json

import numpy as np
import pytest
from sklearn.metrics import accuracy_score, f1_score

from cttm.evaluation.bootstrap import percentile_interval
from cttm.exceptions import ConfigError, DataError
from cttm.report import write_study_report
from cttm.study.plan import draw_plan, write_study
from cttm.study.score import (
    crossed_bootstrap,
    export_answers,
    fleiss_kappa,
    merge_human,
    score_study,
)
from cttm.study.store import AnswerStore

TAUS = (0.2, 0.5, 1.0)


def rule(code, clip):
    """P01 always right; P02 right from τ = 0.5, unsure below; P03 says give below 0.5."""
    truth = "give" if clip.label == 1 else "keep"
    if code == "P01" or clip.tau >= 0.5:
        return truth
    return "unsure" if code == "P02" else "give"


@pytest.fixture(scope="module")
def answered(tiny_events, tmp_path_factory):
    folder = tmp_path_factory.mktemp("study")
    plan, stimuli = draw_plan(tiny_events, dataset={"name": "tiny"}, n_participants=3,
                              events_per_participant=12, taus=TAUS, raters_per_clip=3)
    write_study(folder, plan, stimuli)
    with AnswerStore(folder, plan) as store:
        for p in plan.participants:
            store.consent(p.code, "pytest")
            for i, c in enumerate(p.clips):
                store.serve_current(p.code)
                store.record(p.code, c, rule(p.code, plan.clip(c)), 100.0 * (i + 1))
    return folder, plan


def test_the_human_row_equals_the_metrics_of_the_answers(answered):
    folder, plan = answered
    human = score_study(folder, n_boot=1000)
    assert human["taus"] == list(TAUS)
    for t, tau in enumerate(TAUS):
        y, pred = [], []
        for p in plan.participants:
            for c in p.clips:
                clip = plan.clip(c)
                a = rule(p.code, clip)
                if clip.tau == tau and a != "unsure":
                    y.append(clip.label)
                    pred.append(1 if a == "give" else 0)
        assert human["f1_give"][t] == pytest.approx(f1_score(y, pred, zero_division=0))
        assert human["macro_f1"][t] == pytest.approx(f1_score(y, pred, average="macro"))
        assert human["accuracy"][t] == pytest.approx(accuracy_score(y, pred))
    assert human["n_answers"] == [12, 12, 12]
    assert human["n_unsure"] == [4, 0, 0]  # P02's four clips at τ = 0.2
    assert human["f1_give"][1] == human["f1_give"][2] == 1.0
    assert human["fleiss_kappa"]["per_tau"][1:] == [1.0, 1.0]
    assert human["fleiss_kappa"]["n_clips"] == len(plan.clips)
    assert human["observers"] == {"n_participants": 3, "n_planned_participants": 3,
                                  "n_answers": 36, "n_planned_answers": 36, "complete": True,
                                  "scripted": False}
    for t in range(3):
        low, high = human["ci"]["f1_give"][t]
        assert low <= human["f1_give"][t] <= high
    assert human["response_ms"]["all_median"] == pytest.approx(650.0)


def test_unsure_answers_can_count_as_a_class(answered):
    folder, _ = answered
    as_keep = score_study(folder, n_boot=0, unsure="keep")
    as_give = score_study(folder, n_boot=0, unsure="give")
    left_out = score_study(folder, n_boot=0)
    assert np.sum(as_keep["confusion"]) == 36
    assert np.sum(left_out["confusion"]) == 32
    assert as_keep["f1_give"][0] != as_give["f1_give"][0]
    assert "ci" not in left_out
    with pytest.raises(ConfigError, match="'unsure' parameter"):
        score_study(folder, unsure="skip")
    with pytest.raises(ConfigError, match="n_boot"):
        score_study(folder, n_boot=10)


def test_the_bootstrap_resamples_participants_and_subjects():
    # Participant A is always right, B always wrong, on one subject: the replicates'
    # accuracy is the share of A among two draws: 0, 0.5, 1 with chances 1/4, 1/2, 1/4.
    n = 40
    participant = np.array(["A"] * n + ["B"] * n)
    subject = np.array(["S1"] * (2 * n))
    y = np.tile([0, 1], n)
    pred = np.concatenate([y[:n], 1 - y[n:]])
    reps = crossed_bootstrap(participant, subject, np.zeros(2 * n, dtype=int), y, pred, 1,
                             n_boot=4000, seed=1)["accuracy"][:, 0]
    values, counts = np.unique(np.round(reps, 6), return_counts=True)
    assert values.tolist() == [0.0, 0.5, 1.0]
    np.testing.assert_allclose(counts / 4000, [0.25, 0.5, 0.25], atol=0.03)
    # The same with the roles swapped: one participant, subject S1 right and S2 wrong.
    reps = crossed_bootstrap(np.array(["A"] * (2 * n)), np.array(["S1"] * n + ["S2"] * n),
                             np.zeros(2 * n, dtype=int), y, pred, 1, n_boot=4000,
                             seed=1)["accuracy"][:, 0]
    assert sorted(np.unique(np.round(reps, 6)).tolist()) == [0.0, 0.5, 1.0]
    again = crossed_bootstrap(participant, subject, np.zeros(2 * n, dtype=int), y, pred, 1,
                              n_boot=1000, seed=1)["accuracy"]
    assert np.array_equal(percentile_interval(again), percentile_interval(
        crossed_bootstrap(participant, subject, np.zeros(2 * n, dtype=int), y, pred, 1,
                          n_boot=1000, seed=1)["accuracy"]))


def test_fleiss_kappa():
    assert fleiss_kappa([[3, 0, 0], [0, 3, 0], [0, 0, 3]]) == pytest.approx(1.0)
    # Raters split evenly on every item: agreement below chance.
    assert fleiss_kappa([[1, 1, 0], [1, 1, 0]]) == pytest.approx(-1.0)
    # Items with different numbers of raters; one with a single rating is left out.
    k = fleiss_kappa([[2, 0, 0], [0, 3, 0], [1, 1, 0], [1, 0, 0]])
    p_i = np.array([1.0, 1.0, 0.0])
    p_j = np.array([3, 4, 0]) / 7
    assert k == pytest.approx((p_i.mean() - (p_j ** 2).sum()) / (1 - (p_j ** 2).sum()))
    assert fleiss_kappa([[2, 0], [3, 0]]) is None  # one category only: κ undefined
    assert fleiss_kappa([[1, 0]]) is None


def test_the_row_joins_results_of_the_same_dataset_only(answered, tmp_path):
    folder, plan = answered
    human = score_study(folder, n_boot=1000)
    ds = plan.dataset
    results = {"dataset": {"name": "tiny", "n_events": ds["n_events"],
                           "counts": ds["counts"], "n_subjects": 4},
               "taus": [0.1, 0.2, 0.5, 1.0], "seed": 0, "seconds": {"total": 1.0},
               "methods": {"prefix-lr": {
                   m: [0.5, 0.6, 0.7, 0.8] for m in (
                       "f1_give", "macro_f1", "balanced_accuracy", "f1_give_fold_mean")}
                   | {"f1_give_fold_sd": [0.0] * 4, "all_give_f1": 0.59}}}
    merged = merge_human(plan, human, results)
    assert list(merged["methods"]) == ["prefix-lr", "human"]
    assert merged["methods"]["prefix-lr"] == results["methods"]["prefix-lr"]
    other = {**results, "dataset": {**results["dataset"], "n_events": 99}}
    with pytest.raises(DataError, match="drawn from dataset 'tiny'.*99 events"):
        merge_human(plan, human, other, results_path="elsewhere/results.json")
    paths = write_study_report(merged, tmp_path)
    report = (tmp_path / "report.md").read_text()
    # The study's τ grid is matched to the table's: τ = 0.1 has no human answers.
    assert "| human | — | " in report
    assert "Human observers" in report and "Fleiss' κ" in report
    assert json.loads((tmp_path / "results.json").read_text())["methods"]["human"]["taus"] \
        == list(TAUS)
    assert (tmp_path / "f1_curve.png").stat().st_size > 1000
    assert set(paths) == {"results", "report", "figure"}
    alone = merge_human(plan, human)
    assert list(alone["methods"]) == ["human"] and alone["taus"] == list(TAUS)


def test_answers_from_a_headless_browser_are_labelled_scripted(answered, tmp_path):
    folder, plan = answered
    human = score_study(folder, n_boot=0)
    assert human["label"] == "human observers"
    copy = tmp_path / "copy"
    copy.mkdir()
    for name in ("plan.json", "stimuli.json", "answers.sqlite"):
        (copy / name).write_bytes((folder / name).read_bytes())
    import sqlite3

    with sqlite3.connect(copy / "answers.sqlite") as db:
        db.execute("UPDATE participants SET user_agent = 'Mozilla/5.0 HeadlessChrome/150'")
    scripted = score_study(copy, n_boot=0)
    assert scripted["observers"]["scripted"] and "not human data" in scripted["label"]
    merged = merge_human(plan, scripted)
    write_study_report(merged, tmp_path / "out")
    assert "not human data" in (tmp_path / "out" / "report.md").read_text()


def test_the_answers_export_as_tsv(answered, tmp_path):
    folder, plan = answered
    path = export_answers(folder, tmp_path / "answers.tsv")
    with path.open() as fh:
        rows = list(csv.DictReader(fh, delimiter="\t"))
    assert len(rows) == 36
    first = rows[0]
    clip = plan.clip(first["clip"])
    assert first["label"] == ("give" if clip.label else "keep")
    assert float(first["tau"]) == clip.tau and first["subject"] == clip.subject
    assert first["answer"] == rule(first["participant"], clip)
    assert {r["participant"] for r in rows} == {"P01", "P02", "P03"}
