"""`cttm study create | close | status | score` on a tiny simulated dataset."""

import json

from typer.testing import CliRunner

from cttm.cli import app
from cttm.study.plan import read_plan
from cttm.study.store import AnswerStore

runner = CliRunner()
CREATE = ["study", "create", "synthetic:4x1", "--participants", "3",
          "--events-per-participant", "6", "--taus", "0.5,1.0", "--raters-per-clip", "3",
          "--seed", "4"]


def answer_all(folder, answer_of):
    plan = read_plan(folder)
    with AnswerStore(folder, plan) as store:
        for p in plan.participants:
            store.consent(p.code)
            for c in p.clips:
                store.serve_current(p.code)
                store.record(p.code, c, answer_of(plan.clip(c)), 250.0)


def test_create_score_and_the_guards(tmp_path):
    study = tmp_path / "study"
    r = runner.invoke(app, [*CREATE, "--out", str(study)])
    assert r.exit_code == 0, r.output
    assert "6 clips of synthetic-surgery (seed 0) for 3 participants × 6" in r.output
    assert "participant codes: P01, P02, P03" in r.output
    plan = read_plan(study)
    assert plan.seed == 4 and plan.taus == (0.5, 1.0)
    assert plan.dataset["spec"] == "synthetic:4x1"
    assert "--seed 4" in plan.command
    answer_all(study, lambda clip: "give" if clip.label == 1 else "keep")
    # A folder holding answers is never replaced, even with --force.
    r = runner.invoke(app, [*CREATE, "--out", str(study), "--force"])
    assert r.exit_code == 1 and "holds the answers of a study" in r.output
    r = runner.invoke(app, ["study", "status", str(study)])
    assert r.exit_code == 0 and "P03" in r.output and "6" in r.output
    out = tmp_path / "scored"
    r = runner.invoke(app, ["study", "score", str(study), "--out", str(out),
                            "--n-boot", "1000"])
    assert r.exit_code == 0, r.output
    results = json.loads((out / "results.json").read_text())
    assert results["methods"]["human"]["f1_give"] == [1.0, 1.0]
    assert (out / "answers.tsv").read_text().count("\n") == 19
    assert (out / "report.md").is_file() and (out / "f1_curve.png").is_file()
    # Results of another dataset are refused, naming both; nothing is written.
    other = tmp_path / "other.json"
    other.write_text(json.dumps({**results, "dataset": {**results["dataset"],
                                                        "name": "another", "n_events": 5}}))
    r = runner.invoke(app, ["study", "score", str(study), "--out", str(tmp_path / "x"),
                            "--results", str(other)])
    assert r.exit_code == 1
    assert "drawn from dataset 'synthetic-surgery (seed 0)'" in r.output
    assert "'another'" in r.output and not (tmp_path / "x").exists()
    r = runner.invoke(app, ["study", "close", str(study)])
    assert r.exit_code == 0 and "18 answers kept" in r.output
    assert AnswerStore(study, plan).closed_at is not None


def test_create_refuses_bad_options_with_one_line(tmp_path):
    cases = [
        (["--events-per-participant", "5", "--raters-per-clip", "2"],
         "must be a multiple of --raters-per-clip"),
        (["--taus", "0.5,x"], "--taus must be comma-separated numbers"),
        (["--channels", "Kinect.face_yaw,nope"], "not in the dataset"),
        (["--playback-rate", "0"], "--playback-rate must be a number"),
    ]
    for extra, words in cases:
        r = runner.invoke(app, [*CREATE, "--out", str(tmp_path / "s"), *extra])
        assert r.exit_code == 1 and words in r.output, (extra, r.output)
        assert "Traceback" not in r.output
    mapping = tmp_path / "map.tsv"
    mapping.write_text("participant\tsubject\nA\tP01\nA\tP02\n")
    r = runner.invoke(app, [*CREATE, "--out", str(tmp_path / "s"),
                            "--participant-map", str(mapping)])
    assert r.exit_code == 1 and "participant 'A' listed twice" in r.output
    mapping.write_text("participant\tsubject\nA\tP01\nB\t\nC\tP03\n")
    r = runner.invoke(app, [*CREATE, "--out", str(tmp_path / "s"), "--raters-per-clip", "2",
                            "--participant-map", str(mapping)])
    assert r.exit_code == 0, r.output
    plan = read_plan(tmp_path / "s")
    assert [(p.code, p.subject) for p in plan.participants] == [
        ("A", "P01"), ("B", None), ("C", "P03")]
    r = runner.invoke(app, ["study", "score", str(tmp_path / "nowhere"), "--out",
                            str(tmp_path / "o")])
    assert r.exit_code == 1 and "no such study folder" in r.output
    r = runner.invoke(app, ["study", "score", str(tmp_path / "s"), "--out",
                            str(tmp_path / "o")])
    assert r.exit_code == 1 and "no answers yet" in r.output


def test_serve_refuses_a_busy_or_impossible_port(tmp_path):
    import socket

    study = tmp_path / "study"
    assert runner.invoke(app, [*CREATE, "--out", str(study)]).exit_code == 0
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        r = runner.invoke(app, ["study", "serve", str(study), "--port", str(port)])
    assert r.exit_code == 1
    assert f"Cannot listen on 127.0.0.1:{port}" in r.output and "another --port" in r.output
    r = runner.invoke(app, ["study", "serve", str(study), "--port", "70000"])
    assert r.exit_code == 1 and "--port must be an int in [1, 65535]" in r.output
    r = runner.invoke(app, ["study", "serve", str(tmp_path / "none")])
    assert r.exit_code == 1 and "no such study folder" in r.output
