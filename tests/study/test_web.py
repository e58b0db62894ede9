"""The study's web API (Starlette's test client): the flow, resuming, and every refusal."""

import sqlite3

import pytest

pytest.importorskip("starlette", reason="the study extra (starlette) is not installed")
pytest.importorskip("httpx2", reason="Starlette's test client needs httpx2 (dev extra)")

from starlette.testclient import TestClient

from cttm.study.plan import draw_plan, write_study
from cttm.study.stimulus import manifest_videos
from cttm.study.web import create_app

BASE = "http://127.0.0.1"


@pytest.fixture
def folder(tiny_events, tmp_path):
    plan, stimuli = draw_plan(tiny_events, dataset={"name": "tiny"}, n_participants=3,
                              events_per_participant=6, taus=(0.5, 1.0), raters_per_clip=2,
                              break_every=2)
    write_study(tmp_path, plan, stimuli)
    return tmp_path


def client(folder):
    return TestClient(create_app(folder), base_url=BASE)


def stored(folder):
    with sqlite3.connect(folder / "answers.sqlite") as db:
        return db.execute("SELECT participant, clip, answer FROM answers ORDER BY id").fetchall()


def test_a_participant_answers_every_clip_and_a_new_server_resumes(folder):
    app_client = client(folder)
    plan = app_client.app.state.plan
    assert app_client.get("/").status_code == 200
    assert "Observer study" in app_client.get("/").text
    first = app_client.post("/api/session", json={"code": "P01", "consent": True}).json()
    assert first["consented"] and first["answered"] == 0 and first["total"] == 6
    order = plan.participant("P01").clips
    for i in range(3):
        clip = app_client.get("/api/clip", params={"code": "P01"}).json()
        assert clip["clip"] == order[i]
        assert clip["break_before"] == (i == 2)
        # Nothing of the answer or the rest of the event reaches the page.
        assert set(clip["stimulus"]) >= {"traces", "n_shown", "figure"}
        assert not {"label", "tau", "n_samples", "video"} & set(clip["stimulus"])
        assert len(clip["stimulus"]["traces"]) == plan.clip(order[i]).n_shown
        r = app_client.post("/api/answer", json={"code": "P01", "clip": order[i],
                                                  "answer": "give", "response_ms": 500})
        assert r.status_code == 200 and r.json()["answered"] == i + 1
    app_client.app.state.store.close()
    # A restarted server (a new app on the same folder) and a reloaded page resume.
    again = client(folder)
    state = again.post("/api/session", json={"code": "P01", "consent": False}).json()
    assert state["consented"] and state["answered"] == 3 and state["current"] == order[3]
    assert again.get("/api/clip", params={"code": "P01"}).json()["clip"] == order[3]
    assert len(stored(folder)) == 3


def test_every_bad_request_gets_a_clear_message_and_writes_nothing(folder):
    c = client(folder)
    plan = c.app.state.plan
    mine = plan.participant("P01").clips
    theirs = next(x.clip_id for x in plan.clips if x.clip_id not in mine)
    r = c.post("/api/session", json={"code": "nobody", "consent": True})
    assert r.status_code == 403 and "Unknown participant code 'nobody'" in r.json()["error"]
    r = c.get("/api/clip", params={"code": "P01"})
    assert r.status_code == 403 and "consent" in r.json()["error"]
    c.post("/api/session", json={"code": "P01", "consent": True})
    c.get("/api/clip", params={"code": "P01"})
    bad = [
        ({"code": "P01", "clip": theirs, "answer": "give", "response_ms": 1}, 403,
         "is not one of participant"),
        ({"code": "P01", "clip": mine[1], "answer": "give", "response_ms": 1}, 409,
         "not the current clip"),
        ({"code": "P01", "clip": mine[0], "answer": "yes", "response_ms": 1}, 400,
         "must be one of"),
        ({"code": "P01", "clip": mine[0], "answer": "give"}, 400, "lacks response_ms"),
        ({"code": "P01", "clip": mine[0], "answer": "give", "response_ms": "fast"}, 400,
         "response_ms"),
    ]
    for body, status, words in bad:
        r = c.post("/api/answer", json=body)
        assert r.status_code == status and words in r.json()["error"], (body, r.json())
    for raw in (b"not json", b"[1, 2]", b"\xff\xfe"):
        r = c.post("/api/answer", content=raw)
        assert r.status_code == 400 and "JSON object" in r.json()["error"]
    r = c.post("/api/answer", content=b"{" + b" " * 5000 + b"}")
    assert r.status_code == 413
    r = c.post("/api/session", json={"code": "P01", "consent": "yes"})
    assert r.status_code == 400 and "'consent' must be true or false" in r.json()["error"]
    assert stored(folder) == []
    good = {"code": "P01", "clip": mine[0], "answer": "keep", "response_ms": 321.5}
    assert c.post("/api/answer", json=good).status_code == 200
    r = c.post("/api/answer", json={**good, "answer": "give"})  # a double submit
    assert r.status_code == 409 and "already answered" in r.json()["error"]
    assert stored(folder) == [("P01", mine[0], "keep")]
    c.app.state.store.close_study()
    r = c.post("/api/answer", json={**good, "clip": mine[1]})
    assert r.status_code == 403 and "closed" in r.json()["error"]
    assert c.get("/api/study").json()["closed"]
    assert stored(folder) == [("P01", mine[0], "keep")]


def test_nothing_outside_the_study_is_served(folder):
    c = client(folder)
    for path in ("/plan.json", "/stimuli.json", "/answers.sqlite", "/static/index.html",
                 "/static/web.py", "/static/../plan.json", "/static/%2e%2e/plan.json",
                 "/api/../plan.json", "/api/clip/c01/../../plan.json", "/etc/passwd"):
        r = c.get(path)
        assert r.status_code == 404, path
        assert "error" in r.json()
    assert c.get("/static/app.js").headers["content-type"].startswith("text/javascript")
    assert c.delete("/api/answer").status_code == 405
    # Another Host header (a page of another site reaching the local server) is refused.
    assert TestClient(create_app(folder), base_url="http://evil.example").get("/") \
        .status_code == 400
    headers = c.get("/").headers
    assert "default-src 'self'" in headers["content-security-policy"]


def test_a_video_is_served_for_the_current_clip_only(tiny_events, tmp_path_factory):
    data = tmp_path_factory.mktemp("data")
    (data / "v.webm").write_bytes(b"\x1a\x45\xdf\xa3" + b"\0" * 60)
    (data / "dataset.toml").write_text(
        "".join(f'[[trials]]\nsubject = "P0{s}"\ntrial = "1"\npath = "s{s}"\n'
                'video = "v.webm"\nvideo_offset_s = 1.0\n' for s in (1, 2, 3, 4)))
    folder = tmp_path_factory.mktemp("study")
    plan, stimuli = draw_plan(tiny_events, dataset={"name": "tiny"}, n_participants=2,
                              events_per_participant=4, taus=(0.5, 1.0), raters_per_clip=2,
                              videos=manifest_videos(data))
    write_study(folder, plan, stimuli)
    c = client(folder)
    c.post("/api/session", json={"code": "P01", "consent": True})
    clip = c.get("/api/clip", params={"code": "P01"}).json()
    assert clip["stimulus"]["mode"] == "video"
    r = c.get(f"/api/clip/{clip['clip']}/video", params={"code": "P01"})
    assert r.status_code == 200 and r.content == (data / "v.webm").read_bytes()
    other = plan.participant("P01").clips[1]
    r = c.get(f"/api/clip/{other}/video", params={"code": "P01"})
    assert r.status_code == 403
