"""The study page in a real browser: headless Chromium (Debian's) driven by Playwright.

Three scripted participants with known answer rules complete a small study on the
simulator, by keyboard and by mouse, through `cttm study serve` running as its own
process; the server is killed in the middle and restarted, a page is reloaded, and the
scored F1(τ) must equal the value computed from the rules. A screenshot of a clip page is
kept in runs/test-artefacts/.
"""

import os
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from sklearn.metrics import f1_score

from cttm.study.plan import draw_plan, write_study
from cttm.study.score import score_study
from cttm.study.store import AnswerStore

ARTEFACTS = Path(__file__).resolve().parents[2] / "runs" / "test-artefacts"
TAUS = (0.2, 1.0)
KEYS = {"keep": "k", "give": "g", "unsure": "n"}


def _missing(reason: str) -> None:
    # CI installs Chromium (.ci/run), so there a missing browser is a failure, not a skip.
    if os.environ.get("CI"):
        pytest.fail(f"{reason} (CI must run the browser tests: .ci/run installs chromium)")
    pytest.skip(reason)


def _chromium() -> str:
    for name in (os.environ.get("CTTM_CHROMIUM", ""), "chromium", "chromium-browser"):
        if name and (path := shutil.which(name)):
            return path
    _missing("no Chromium on this machine (apt-get install chromium) for the browser tests")
    raise AssertionError  # not reached


@pytest.fixture(scope="module")
def browser():
    executable = _chromium()
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _missing("Playwright is not installed (pip install -e '.[dev]')")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=executable, headless=True,
                              args=["--no-sandbox", "--disable-gpu"])
        yield b
        b.close()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """`cttm study serve FOLDER` as a child process on a loopback port."""

    def __init__(self, folder: Path, port: int) -> None:
        self.folder, self.port = folder, port
        self.url = f"http://127.0.0.1:{port}/"
        self.process = None

    def start(self) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-m", "cttm.cli", "study", "serve", str(self.folder), "--port",
             str(self.port)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise AssertionError(f"the server stopped: {self.process.stdout.read()}")
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.2):
                    return
            except OSError:
                time.sleep(0.1)
        raise AssertionError("the server did not start within 30 s")

    def kill(self) -> None:
        # A hard kill, as a power cut would: only what was committed survives.
        self.process.send_signal(signal.SIGKILL)
        self.process.wait(timeout=10)

    def stop(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            self.process.wait(timeout=10)


@pytest.fixture(scope="module")
def study(tiny_events, tmp_path_factory):
    folder = tmp_path_factory.mktemp("browser-study")
    plan, stimuli = draw_plan(tiny_events, dataset={"name": "tiny"}, n_participants=3,
                              events_per_participant=6, taus=TAUS, raters_per_clip=3,
                              break_every=4, playback_rate=8.0, seed=2)
    write_study(folder, plan, stimuli)
    server = Server(folder, free_port())
    server.start()
    yield folder, plan, server
    server.stop()


def rule(code: str, clip) -> str:
    """P01 is always right; P02 says give before the end, right at τ = 1; P03 is not sure
    before the end and says keep at τ = 1."""
    truth = "give" if clip.label == 1 else "keep"
    if code == "P01":
        return truth
    if code == "P02":
        return "give" if clip.tau < 1.0 else truth
    return "unsure" if clip.tau < 1.0 else "keep"


def stored(folder: Path) -> list[tuple]:
    with sqlite3.connect(folder / "answers.sqlite") as db:
        return db.execute("SELECT participant, clip, answer FROM answers ORDER BY id").fetchall()


def current_clip(page) -> str:
    page.wait_for_selector("#answers[data-ready='1']", timeout=10_000)
    return page.get_attribute("#trial", "data-clip")


def answer_one(page, plan, code: str, by: str) -> str:
    """Answer the clip on screen by the participant's rule; returns the clip id, or
    "break" when a break screen followed (and was dismissed)."""
    clip_id = current_clip(page)
    choice = rule(code, plan.clip(clip_id))
    if by == "keys":
        page.keyboard.press(KEYS[choice])
    else:
        page.click(f"#{choice}")
    page.wait_for_function(
        "prev => !document.querySelector('#done').hidden"
        " || !document.querySelector('#pause').hidden"
        " || (document.querySelector('#trial').dataset.clip !== prev"
        "     && document.querySelector('#answers').dataset.ready === '1')",
        arg=clip_id, timeout=10_000)
    if page.is_visible("#pause"):
        page.click("#resume")
        return "break"
    return clip_id


def sign_in(page, url: str, code: str) -> None:
    page.goto(url)
    page.fill("#code", code)
    page.check("#consent")
    page.click("#start")


def test_three_scripted_participants_complete_the_study(browser, study):
    folder, plan, server = study
    context = browser.new_context(viewport={"width": 1000, "height": 720})
    page = context.new_page()
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    # Bad input in the page: no consent, an unknown code.
    page.goto(server.url)
    page.fill("#code", "P01")
    page.click("#start")
    assert "tick the consent box" in page.text_content("#message")
    sign_in(page, server.url, "P99")
    page.wait_for_selector("#message:not([hidden])")
    assert "Unknown participant code 'P99'" in page.text_content("#message")
    assert stored(folder) == []

    # P01 by keyboard; the first clip page is kept as a screenshot.
    sign_in(page, server.url, "P01")
    current_clip(page)
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTEFACTS / "study_clip_page.png"))
    assert page.text_content("#progress-text") == "0 / 6"
    for _ in range(3):
        answer_one(page, plan, "P01", "keys")
    assert len(stored(folder)) == 3

    # The server dies mid-study; a new one on the same folder resumes P01 where they were.
    server.kill()
    server.start()
    page.reload()
    clip_id = current_clip(page)
    assert clip_id == plan.participant("P01").clips[3]
    assert page.text_content("#progress-text") == "3 / 6"
    # A break after every 4 clips (break_every=4): after the 4th answer, not before.
    assert [answer_one(page, plan, "P01", "keys") == "break" for _ in range(3)] == \
        [True, False, False]
    page.wait_for_selector("#done:not([hidden])")
    assert "All 6 clips are answered" in page.text_content("#done-text")

    # P02 by mouse, with a reload in the middle and a double click that must count once.
    page2 = context.new_page()
    sign_in(page2, server.url, "P02")
    answer_one(page2, plan, "P02", "mouse")
    clip_id = current_clip(page2)
    choice = rule("P02", plan.clip(clip_id))
    page2.dblclick(f"#{choice}")
    page2.wait_for_function("prev => document.querySelector('#trial').dataset.clip !== prev",
                            arg=clip_id, timeout=10_000)
    assert [r[1] for r in stored(folder) if r[0] == "P02"] == \
        list(plan.participant("P02").clips[:2])
    page2.reload()  # the code is kept for this tab: no sign-in again
    assert current_clip(page2) == plan.participant("P02").clips[2]
    assert page2.text_content("#progress-text") == "2 / 6"
    for _ in range(4):
        answer_one(page2, plan, "P02", "mouse")
    page2.wait_for_selector("#done:not([hidden])")

    # P03 mixes keys and buttons in a fresh browser context, and opens a second tab: the
    # clip answered in one tab is refused in the other, which moves on to the next clip.
    other = browser.new_context()
    page3 = other.new_page()
    sign_in(page3, server.url, "P03")
    answer_one(page3, plan, "P03", "mouse")
    twin = other.new_page()
    sign_in(twin, server.url, "P03")
    shared = current_clip(twin)
    assert shared == current_clip(page3) == plan.participant("P03").clips[1]
    answer_one(page3, plan, "P03", "keys")
    twin.keyboard.press(KEYS[rule("P03", plan.clip(shared))])
    twin.wait_for_function("prev => document.querySelector('#trial').dataset.clip !== prev",
                           arg=shared, timeout=10_000)
    assert "already answered" in twin.text_content("#message")
    assert current_clip(twin) == plan.participant("P03").clips[2]
    twin.close()
    assert [r[1] for r in stored(folder) if r[0] == "P03"] == \
        list(plan.participant("P03").clips[:2])
    for i in range(2, 6):
        answer_one(page3, plan, "P03", "keys" if i % 2 else "mouse")
    page3.wait_for_selector("#done:not([hidden])")
    assert errors == []

    # Every answer once, as the rules say; the scored F1(τ) equals the rules' F1(τ).
    rows = stored(folder)
    assert len(rows) == 18 and len({(p, c) for p, c, _ in rows}) == 18
    for code, clip_id, answer in rows:
        assert answer == rule(code, plan.clip(clip_id))
    human = score_study(folder, n_boot=1000)
    for t, tau in enumerate(TAUS):
        y, pred = [], []
        for p in plan.participants:
            for c in p.clips:
                clip = plan.clip(c)
                a = rule(p.code, clip)
                if clip.tau == tau and a != "unsure":
                    y.append(clip.label)
                    pred.append(int(a == "give"))
        assert human["f1_give"][t] == pytest.approx(f1_score(y, pred, zero_division=0))
    assert human["observers"]["scripted"]  # a headless browser is never human data
    assert all(ms >= 0 for ms in human["response_ms"]["median"])

    # A closed study says so on the page and takes nothing more.
    with AnswerStore(folder, plan) as store:
        store.close_study()
    page4 = other.new_page()
    page4.goto(server.url)
    page4.wait_for_selector("#message:not([hidden])")
    assert "closed" in page4.text_content("#message")
    assert len(stored(folder)) == 18
    context.close()
    other.close()


RECORD_WEBM = """async (seconds) => {
  // A test video made in the browser itself: a canvas whose colour and printed clock
  // change over `seconds`, recorded as WebM.
  const c = document.createElement('canvas'); c.width = 160; c.height = 120;
  const g = c.getContext('2d');
  const recorder = new MediaRecorder(c.captureStream(25), {mimeType: 'video/webm'});
  const chunks = []; recorder.ondataavailable = (e) => chunks.push(e.data);
  recorder.start();
  const t0 = performance.now();
  await new Promise((done) => { const frame = () => {
    const t = (performance.now() - t0) / 1000;
    g.fillStyle = `hsl(${t * 120}, 80%, 50%)`; g.fillRect(0, 0, 160, 120);
    g.fillStyle = '#000'; g.fillText(t.toFixed(2), 10, 60);
    if (t < seconds) requestAnimationFrame(frame); else done(); }; frame(); });
  recorder.stop(); await new Promise((r) => { recorder.onstop = r; });
  const bytes = new Uint8Array(await new Blob(chunks).arrayBuffer());
  let text = ''; for (const b of bytes) text += String.fromCharCode(b);
  return btoa(text);
}"""


def test_a_video_clip_plays_from_the_event_start_to_its_pause_point(browser, tiny_events,
                                                                    tmp_path_factory):
    import base64

    page = browser.new_page()
    page.set_content("<p>recording</p>")
    data = tmp_path_factory.mktemp("video-data")
    (data / "clip.webm").write_bytes(base64.b64decode(page.evaluate(RECORD_WEBM, 2.5)))
    page.close()
    options = dict(dataset={"name": "tiny"}, n_participants=1, events_per_participant=4,
                   taus=(0.5, 1.0), raters_per_clip=1, seed=5)
    first = draw_plan(tiny_events, **options)[0]
    clip = first.clip(first.participant("P01").clips[0])
    # The trial's video starts 0.4 s before the first clip's event (recording time =
    # video time + offset).
    offset = clip.onset_s - 0.4
    (data / "dataset.toml").write_text(
        f'[[trials]]\nsubject = "{clip.subject}"\ntrial = "{clip.trial}"\npath = "t"\n'
        f'video = "clip.webm"\nvideo_offset_s = {offset!r}\n')
    from cttm.study.stimulus import manifest_videos

    folder = tmp_path_factory.mktemp("video-study")
    plan, stimuli = draw_plan(tiny_events, videos=manifest_videos(data), **options)
    assert plan.participant("P01").clips[0] == clip.clip_id
    stimulus = stimuli[clip.clip_id]
    assert stimulus["mode"] == "video" and stimulus["start_s"] == pytest.approx(0.4)
    write_study(folder, plan, stimuli)
    server = Server(folder, free_port())
    server.start()
    try:
        page = browser.new_page()
        sign_in(page, server.url, "P01")
        assert current_clip(page) == clip.clip_id
        assert page.is_hidden("#figure") and page.is_hidden("#traces")
        played = page.evaluate("""() => { const v = document.getElementById('video');
            return {paused: v.paused, now: v.currentTime,
                    start: v.played.length ? v.played.start(0) : null}; }""")
        assert played["paused"]
        assert played["start"] == pytest.approx(stimulus["start_s"], abs=0.15)
        assert stimulus["stop_s"] - 0.05 <= played["now"] <= stimulus["stop_s"] + 0.25
        page.keyboard.press("g")
        page.wait_for_function("() => document.querySelector('#progress-text').textContent"
                               " === '1 / 4'", timeout=10_000)
        assert stored(folder) == [("P01", clip.clip_id, "give")]
    finally:
        server.stop()
