"""The answers of a study, in SQLite (the standard library's sqlite3): one row per answer.

Every write is one transaction committed before the call returns, so the page is given
the next clip only once the answer it sent is on disk; a reload or a server restart reads
where each participant is from the database alone and loses nothing. Each check a request
can fail (unknown participant code, a clip not assigned or not the participant's current
one, an answer given twice, a closed study, a malformed value) raises a `StudyRequestError`
with the HTTP status the page gets, and writes nothing.

Tables::

    meta          key, value: the plan's sha256 (the database belongs to that plan),
                  created_at, closed_at
    participants  code, consented_at, user_agent
    served        participant, clip, position, served_at (first time the clip was served)
    answers       id, participant, clip, position, tau, answer (keep | give | unsure),
                  response_ms (from the pause point to the answer, measured in the page),
                  served_at, answered_at (UTC, ISO 8601), user_agent
"""

from __future__ import annotations

import math
import sqlite3
import threading
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from cttm.exceptions import DataError
from cttm.study.plan import StudyPlan, plan_digest

__all__ = ["ANSWERS", "DATABASE_FILE", "AnswerStore", "StudyRequestError", "utc_now"]

DATABASE_FILE = "answers.sqlite"
ANSWERS = ("keep", "give", "unsure")
# A response time longer than this is not a response to the clip (the page was left open).
MAX_RESPONSE_MS = 24 * 3600 * 1000.0
_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS participants (
    code TEXT PRIMARY KEY, consented_at TEXT NOT NULL, user_agent TEXT NOT NULL DEFAULT '');
CREATE TABLE IF NOT EXISTS served (
    participant TEXT NOT NULL, clip TEXT NOT NULL, position INTEGER NOT NULL,
    served_at TEXT NOT NULL, PRIMARY KEY (participant, clip));
CREATE TABLE IF NOT EXISTS answers (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    participant TEXT NOT NULL, clip TEXT NOT NULL, position INTEGER NOT NULL,
    tau REAL NOT NULL, answer TEXT NOT NULL CHECK (answer IN ('keep', 'give', 'unsure')),
    response_ms REAL NOT NULL, served_at TEXT NOT NULL, answered_at TEXT NOT NULL,
    user_agent TEXT NOT NULL DEFAULT '',
    UNIQUE (participant, clip), UNIQUE (participant, position));
"""


class StudyRequestError(DataError):
    """A request the study refuses; `status` is the HTTP status the page gets."""

    def __init__(self, message: str, status: int = 400) -> None:
        super().__init__(message)
        self.status = status


def utc_now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


class AnswerStore:
    """The answers database of one study folder, bound to its plan.

    Parameters
    ----------
    folder : path
        The study folder (answers.sqlite is created there when absent).
    plan : StudyPlan
        The folder's plan; a database made for another plan is refused.
    create : bool
        Create the database when it does not exist (the server does; scoring does not).
    """

    def __init__(self, folder: str | Path, plan: StudyPlan, *, create: bool = True) -> None:
        self.folder = Path(folder)
        self.plan = plan
        self.path = self.folder / DATABASE_FILE
        if not create and not self.path.is_file():
            raise DataError(f"{self.path}: no answers yet; serve the study first "
                            "('cttm study serve').")
        digest = plan_digest(self.folder)
        self._lock = threading.Lock()
        try:
            self._db = sqlite3.connect(self.path, check_same_thread=False,
                                       isolation_level=None)
            self._db.execute("PRAGMA synchronous = FULL")
            self._db.executescript(_SCHEMA)
            row = self._db.execute("SELECT value FROM meta WHERE key = 'plan_sha256'").fetchone()
        except sqlite3.DatabaseError as exc:
            raise DataError(f"{self.path}: not a readable answers database ({exc}).") from None
        if row is None:
            with self._transaction() as db:
                db.execute("INSERT INTO meta VALUES ('plan_sha256', ?), ('created_at', ?)",
                           (digest, utc_now()))
        elif row[0] != digest:
            self._db.close()
            raise DataError(
                f"{self.path} holds the answers of another plan (sha256 {row[0][:12]}…) than "
                f"{self.folder / 'plan.json'} (sha256 {digest[:12]}…): the plan was replaced or "
                "the database was copied from another study; nothing was changed.")
        self._order = {p.code: p.clips for p in plan.participants}

    # -- plumbing ----------------------------------------------------------------------
    def _transaction(self) -> Any:
        store = self

        class _Tx:
            def __enter__(self) -> sqlite3.Connection:
                store._db.execute("BEGIN IMMEDIATE")
                return store._db

            def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
                store._db.execute("ROLLBACK" if exc_type is not None else "COMMIT")

        return _Tx()

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def __enter__(self) -> AnswerStore:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- state -------------------------------------------------------------------------
    @property
    def closed_at(self) -> str | None:
        row = self._db.execute("SELECT value FROM meta WHERE key = 'closed_at'").fetchone()
        return None if row is None else str(row[0])

    def close_study(self) -> str:
        """Close the study: no further consent or answer is accepted. Returns the time."""
        with self._lock, self._transaction() as db:
            when = utc_now()
            db.execute("INSERT OR REPLACE INTO meta VALUES ('closed_at', ?)", (when,))
            return when

    def reopen_study(self) -> None:
        with self._lock, self._transaction() as db:
            db.execute("DELETE FROM meta WHERE key = 'closed_at'")

    def _check_open(self) -> None:
        if self.closed_at is not None:
            raise StudyRequestError(f"This study was closed on {self.closed_at}; no more "
                                    "answers are taken.", status=403)

    def _clips_of(self, code: Any) -> tuple[str, ...]:
        if not isinstance(code, str) or not code.strip():
            raise StudyRequestError("No participant code was given: enter the code on your "
                                    "sheet.")
        if code not in self._order:
            raise StudyRequestError(f"Unknown participant code {code[:40]!r}: check the code "
                                    "on your sheet.", status=403)
        return self._order[code]

    def _answered(self, code: str) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM answers WHERE participant = ?",
                                    (code,)).fetchone()[0])

    def has_consented(self, code: Any) -> bool:
        self._clips_of(code)
        return self._db.execute("SELECT 1 FROM participants WHERE code = ?",
                                (code,)).fetchone() is not None

    def consent(self, code: Any, user_agent: str = "") -> dict[str, Any]:
        """Record the participant's consent (once) and return their progress."""
        with self._lock:
            self._clips_of(code)
            self._check_open()
            with self._transaction() as db:
                db.execute("INSERT OR IGNORE INTO participants VALUES (?, ?, ?)",
                           (code, utc_now(), str(user_agent)[:300]))
            return self._progress(code)

    def progress(self, code: Any) -> dict[str, Any]:
        with self._lock:
            return self._progress(code)

    def _progress(self, code: str) -> dict[str, Any]:
        clips = self._clips_of(code)
        done = self._answered(code)
        return {"participant": code, "answered": done, "total": len(clips),
                "current": clips[done] if done < len(clips) else None,
                "finished": done >= len(clips), "closed": self.closed_at is not None}

    def serve_current(self, code: Any) -> dict[str, Any]:
        """The participant's current clip (recording when it was first served)."""
        with self._lock:
            clips = self._clips_of(code)
            self._check_open()
            if not self.has_consented(code):
                raise StudyRequestError("Please read and accept the consent text first.",
                                        status=403)
            state = self._progress(code)
            if state["finished"]:
                return state
            position = state["answered"]
            with self._transaction() as db:
                db.execute("INSERT OR IGNORE INTO served VALUES (?, ?, ?, ?)",
                           (code, clips[position], position, utc_now()))
            return {**state, "position": position}

    def record(self, code: Any, clip: Any, answer: Any, response_ms: Any,
               user_agent: str = "") -> dict[str, Any]:
        """Store one answer (committed before returning) and return the new progress."""
        with self._lock:
            clips = self._clips_of(code)
            self._check_open()
            if not isinstance(clip, str) or clip not in clips:
                raise StudyRequestError(f"Clip {str(clip)[:40]!r} is not one of participant "
                                        f"{code!r}'s clips; nothing was stored.", status=403)
            if answer not in ANSWERS:
                raise StudyRequestError(f"The answer must be one of {', '.join(ANSWERS)}. Got "
                                        f"{str(answer)[:40]!r}; nothing was stored.")
            if isinstance(response_ms, bool) or not isinstance(response_ms, int | float) or \
                    not math.isfinite(response_ms) or not 0 <= response_ms <= MAX_RESPONSE_MS:
                raise StudyRequestError("response_ms must be a number of milliseconds in "
                                        f"[0, {MAX_RESPONSE_MS:.0f}]. Got "
                                        f"{str(response_ms)[:40]!r}; nothing was stored.")
            previous = self._db.execute(
                "SELECT answer, answered_at FROM answers WHERE participant = ? AND clip = ?",
                (code, clip)).fetchone()
            if previous is not None:
                raise StudyRequestError(f"Clip {clip} was already answered ({previous[0]!r} at "
                                        f"{previous[1]}); the first answer stands and nothing "
                                        "was stored.", status=409)
            position = self._answered(code)
            if clips[position] != clip:
                raise StudyRequestError(f"Clip {clip} is not the current clip of participant "
                                        f"{code!r} (that is {clips[position]}); nothing was "
                                        "stored.", status=409)
            served = self._db.execute(
                "SELECT served_at FROM served WHERE participant = ? AND clip = ?",
                (code, clip)).fetchone()
            if served is None:
                raise StudyRequestError(f"Clip {clip} was not shown yet; nothing was stored.",
                                        status=409)
            with self._transaction() as db:
                db.execute(
                    "INSERT INTO answers (participant, clip, position, tau, answer, "
                    "response_ms, served_at, answered_at, user_agent) "
                    "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    (code, clip, position, self.plan.clip(clip).tau, answer,
                     float(response_ms), served[0], utc_now(), str(user_agent)[:300]))
            return self._progress(code)

    def answers(self) -> list[dict[str, Any]]:
        """Every answer, in the order they were given."""
        with self._lock:
            cur = self._db.execute(
                "SELECT id, participant, clip, position, tau, answer, response_ms, served_at, "
                "answered_at, user_agent FROM answers ORDER BY id")
            names = [d[0] for d in cur.description]
            return [dict(zip(names, row, strict=True)) for row in cur.fetchall()]

    def participants(self) -> list[dict[str, Any]]:
        with self._lock:
            cur = self._db.execute("SELECT code, consented_at, user_agent FROM participants "
                                   "ORDER BY code")
            return [{"code": c, "consented_at": t, "user_agent": ua} for c, t, ua in cur]
