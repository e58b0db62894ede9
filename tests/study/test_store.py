"""The answers database: one committed row per answer, every bad request refused unwritten."""

import re
import sqlite3

import pytest

from cttm.exceptions import DataError
from cttm.study.plan import draw_plan, write_study
from cttm.study.store import AnswerStore, StudyRequestError


@pytest.fixture
def study(tiny_events, tmp_path):
    plan, stimuli = draw_plan(tiny_events, dataset={"name": "tiny"}, n_participants=3,
                              events_per_participant=6, taus=(0.5, 1.0), raters_per_clip=2)
    write_study(tmp_path, plan, stimuli)
    return tmp_path, plan


def rows(folder):
    with sqlite3.connect(folder / "answers.sqlite") as db:
        return db.execute("SELECT participant, clip, position, tau, answer, response_ms "
                          "FROM answers ORDER BY id").fetchall()


def test_answers_are_committed_in_order_and_survive_a_reopen(study):
    folder, plan = study
    store = AnswerStore(folder, plan)
    store.consent("P01", "test-agent")
    clips = plan.participant("P01").clips
    for i, answer in enumerate(["give", "keep", "unsure"]):
        state = store.serve_current("P01")
        assert state["current"] == clips[i] and state["position"] == i
        after = store.record("P01", clips[i], answer, 100.0 + i)
        assert after["answered"] == i + 1
        # Committed: another connection sees the row before the next clip is served.
        assert len(rows(folder)) == i + 1
    store.close()
    again = AnswerStore(folder, plan)
    assert again.progress("P01") == {"participant": "P01", "answered": 3, "total": 6,
                                     "current": clips[3], "finished": False, "closed": False}
    assert [r[4] for r in rows(folder)] == ["give", "keep", "unsure"]
    assert rows(folder)[0][3] == plan.clip(clips[0]).tau


def test_bad_requests_are_refused_and_write_nothing(study):
    folder, plan = study
    store = AnswerStore(folder, plan)
    with pytest.raises(StudyRequestError, match="Unknown participant code 'P99'") as e:
        store.consent("P99")
    assert e.value.status == 403
    with pytest.raises(StudyRequestError, match="consent"):
        store.serve_current("P01")
    store.consent("P01")
    mine = plan.participant("P01").clips
    theirs = [c.clip_id for c in plan.clips if c.clip_id not in mine]
    store.serve_current("P01")
    cases = [
        (("P01", theirs[0], "give", 10.0), "not one of participant 'P01'", 403),
        (("P01", mine[1], "give", 10.0), "not the current clip", 409),
        (("P01", mine[0], "maybe", 10.0), "must be one of keep, give, unsure", 400),
        (("P01", mine[0], "give", -1.0), "response_ms", 400),
        (("P01", mine[0], "give", float("nan")), "response_ms", 400),
        (("P01", mine[0], "give", "12"), "response_ms", 400),
        (("P01", ["x"], "give", 1.0), "not one of", 403),
        ((None, mine[0], "give", 1.0), "No participant code was given", 400),
        (("", mine[0], "give", 1.0), "No participant code was given", 400),
    ]
    for args, words, status in cases:
        with pytest.raises(StudyRequestError, match=words) as e:
            store.record(*args)
        assert e.value.status == status
    assert rows(folder) == []
    store.record("P01", mine[0], "give", 10.0)
    with pytest.raises(StudyRequestError, match="already answered") as e:
        store.record("P01", mine[0], "keep", 10.0)
    assert e.value.status == 409
    assert [r[4] for r in rows(folder)] == ["give"]
    # A clip not yet served cannot be answered.
    with pytest.raises(StudyRequestError, match="not shown yet"):
        store.record("P01", mine[1], "give", 10.0)


def test_a_closed_study_takes_no_answers(study):
    folder, plan = study
    store = AnswerStore(folder, plan)
    store.consent("P02")
    store.serve_current("P02")
    when = store.close_study()
    with pytest.raises(StudyRequestError, match=re.escape(f"closed on {when}")) as e:
        store.record("P02", plan.participant("P02").clips[0], "give", 10.0)
    assert e.value.status == 403
    with pytest.raises(StudyRequestError, match="closed"):
        store.consent("P01")
    assert rows(folder) == []
    store.reopen_study()
    store.record("P02", plan.participant("P02").clips[0], "give", 10.0)
    assert len(rows(folder)) == 1


def test_a_database_of_another_plan_is_refused(study, tiny_events, tmp_path_factory):
    folder, plan = study
    AnswerStore(folder, plan).close()
    other_folder = tmp_path_factory.mktemp("other")
    other, stimuli = draw_plan(tiny_events, dataset={"name": "tiny"}, n_participants=3,
                               events_per_participant=6, taus=(0.5, 1.0), raters_per_clip=2,
                               seed=9)
    write_study(other_folder, other, stimuli)
    (other_folder / "answers.sqlite").write_bytes((folder / "answers.sqlite").read_bytes())
    with pytest.raises(DataError, match="answers of another plan"):
        AnswerStore(other_folder, other)
    with pytest.raises(DataError, match="no answers yet"):
        AnswerStore(tmp_path_factory.mktemp("empty"), plan, create=False)
