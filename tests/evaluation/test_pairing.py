"""Pairing results files afterwards: per-subject counts, `pair_results`, `cttm compare`."""

import copy
import json

import numpy as np
import pytest
from toy import bump_events
from typer.testing import CliRunner

from cttm.cli import app
from cttm.evaluation import build_results, evaluate_early
from cttm.evaluation.bootstrap import metrics_from_counts
from cttm.evaluation.results import pair_many, pair_results
from cttm.exceptions import DataError
from cttm.models.prefix_lr import PrefixLogisticClassifier

TAUS = (0.3, 0.6, 1.0)


@pytest.fixture(scope="module")
def runs():
    X, y, g = bump_events(seed=3, n=48, m=3, bump=1.2, subjects=4)
    g = np.array([f"S{k}" for k in g])
    evs = {
        "strong": evaluate_early(PrefixLogisticClassifier(taus=TAUS), X, y, g, taus=TAUS,
                                 method="strong"),
        "weak": evaluate_early(PrefixLogisticClassifier(taus=TAUS, C=1e-4, n_features=1),
                               X, y, g, taus=TAUS, method="weak"),
    }

    def results(names):
        return build_results(dataset={"name": "toy"}, evaluations={n: evs[n] for n in names},
                             config={}, seed=0, seconds={}, n_boot=1000, reference="weak")

    return results


def test_group_counts_add_up_to_the_pooled_confusion(runs):
    res = runs(["strong"])
    block = res["methods"]["strong"]
    counts = np.array(list(block["confusion_by_group"].values()), dtype=float)
    assert sorted(block["confusion_by_group"]) == ["S0", "S1", "S2", "S3"]
    pooled = counts.sum(axis=0)  # (n_τ, 4)
    assert np.array_equal(pooled.reshape(len(TAUS), 2, 2), np.array(block["confusion"]))
    assert np.allclose(metrics_from_counts(pooled)["macro_f1"], block["macro_f1"])


def test_pairing_two_files_equals_the_run_of_both(runs):
    together = runs(["strong", "weak"])
    alone_a, alone_b = runs(["strong"]), runs(["weak"])
    # each file alone has no differences block; the pair must equal the joint run's
    assert "differences" not in alone_a
    got = pair_results(alone_a, "strong", alone_b, "weak", sources=("a.json", "b.json"))
    want = together["differences"]["strong"]
    for metric in ("macro_f1", "f1_give", "balanced_accuracy"):
        assert got[metric] == want[metric]
    assert got["n_boot"] == 1000 and got["seed"] == 0
    # the methods really differ, so equality is not the trivial zero
    assert any(abs(d) > 0.01 for d in got["macro_f1"]["diff"])


def test_pair_many_gathers_methods_and_checks_repeated_ones(runs):
    a, b = runs(["strong", "weak"]), runs(["weak"])
    pairs = pair_many([("a.json", a), ("b.json", b)], "weak")
    assert list(pairs["differences"]) == ["strong"]
    assert pairs["files"] == {"strong": "a.json", "weak": "a.json"}
    forged = copy.deepcopy(b)
    cell = forged["methods"]["weak"]["confusion_by_group"]["S1"][0]
    cell[0], cell[1] = cell[0] - 1, cell[1] + 1  # one keep event now predicted give
    with pytest.raises(DataError, match=r"'weak' has other predictions in b\.json than in "
                                        r"a\.json"):
        pair_many([("a.json", a), ("b.json", forged)], "weak")
    with pytest.raises(DataError, match="reference method 'nope'"):
        pair_many([("a.json", a)], "nope")
    with pytest.raises(DataError, match="No file holds method 'nope'"):
        pair_many([("a.json", a)], "weak", methods=["nope"])


def test_pairing_refuses_other_events_subjects_datasets_and_old_files(runs):
    a, b = runs(["strong"]), runs(["weak"])
    moved = copy.deepcopy(b)
    cell = moved["methods"]["weak"]["confusion_by_group"]["S2"][1]
    cell[3] += 1  # one more give event for S2 at τ = 0.6
    with pytest.raises(DataError, match="Subject 'S2' has other events in a.json"):
        pair_results(a, "strong", moved, "weak", sources=("a.json", "b.json"))
    fewer = copy.deepcopy(b)
    del fewer["methods"]["weak"]["confusion_by_group"]["S3"]
    with pytest.raises(DataError, match="tested different subjects"):
        pair_results(a, "strong", fewer, "weak", sources=("a.json", "b.json"))
    other = copy.deepcopy(b)
    other["dataset"]["name"] = "hri"
    with pytest.raises(DataError, match="dataset 'toy' and b.json of 'hri'"):
        pair_results(a, "strong", other, "weak", sources=("a.json", "b.json"))
    old = copy.deepcopy(b)
    del old["methods"]["weak"]["confusion_by_group"]
    with pytest.raises(DataError, match="b.json: method 'weak' has no per-subject confusion"):
        pair_results(a, "strong", old, "weak", sources=("a.json", "b.json"))
    bad = copy.deepcopy(b)
    bad["methods"]["weak"]["confusion_by_group"]["S0"] = [[1, 2, 3]] * len(TAUS)
    with pytest.raises(DataError, match=r"must hold 3 non-negative \[tn, fp, fn, tp\]"):
        pair_results(a, "strong", bad, "weak", sources=("a.json", "b.json"))


def test_compare_command_prints_writes_and_names_the_file_at_fault(runs, tmp_path):
    pa, pb = tmp_path / "a.json", tmp_path / "b.json"
    pa.write_text(json.dumps(runs(["strong"])))
    pb.write_text(json.dumps(runs(["weak"])))
    out = tmp_path / "pairs.json"
    r = CliRunner().invoke(app, ["compare", str(pa), str(pb), "--reference", "weak",
                                 "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "strong" in r.output and "B = 1000" in r.output
    written = json.loads(out.read_text())
    assert written["differences"]["strong"]["macro_f1"] == \
        runs(["strong", "weak"])["differences"]["strong"]["macro_f1"]
    assert (tmp_path / "pairs.png").stat().st_size > 1000
    r = CliRunner().invoke(app, ["compare", str(pa), "--reference", "weak"])
    assert r.exit_code != 0 and "reference method 'weak'" in r.output
    r = CliRunner().invoke(app, ["compare", str(pa), str(pb), "--reference", "weak",
                                 "--metric", "auc"])
    assert r.exit_code != 0 and "--metric must be one of" in r.output
