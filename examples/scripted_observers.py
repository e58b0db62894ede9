"""Scripted observers answer an observer study through its page: a demonstration only.

Each scripted participant signs in to `cttm study serve` in headless Chromium and answers
every clip by a fixed rule that reads the cues on screen: "give" when the figure speaks or
its head has turned toward the nurse by more than the participant's threshold, "not sure"
when fewer than `unsure_below` samples were shown, else "keep". The answers go through the
page and the server like anyone's, and because they come from a headless browser
`cttm study score` labels the row scripted: it shows the tool working, never human
performance.

    python examples/scripted_observers.py STUDY [--chromium /usr/bin/chromium]

Needs Playwright (`pip install playwright`) and a Chromium (`apt-get install chromium`).
"""

from __future__ import annotations

import argparse
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

from cttm.study.plan import read_plan

# Per participant: head-turn threshold (degrees) and the fewest samples they will judge.
RULES = [(5.0, 3), (7.0, 2), (9.0, 4), (11.0, 2), (6.0, 3), (8.0, 2)]
KEYS = {"keep": "k", "give": "g", "unsure": "n"}


def decide(stimulus: dict, yaw_threshold_deg: float, unsure_below: int) -> str:
    if stimulus["n_shown"] < unsure_below:
        return "unsure"
    figure = stimulus["figure"]
    yaw = figure["head_yaw_deg"]
    speaking = max(figure["speech"]) > stimulus["speech_threshold"]
    return "give" if speaking or max(yaw) - yaw[0] > yaw_threshold_deg else "keep"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", type=Path)
    parser.add_argument("--chromium", default=shutil.which("chromium") or "chromium")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    plan = read_plan(args.study)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = subprocess.Popen([sys.executable, "-m", "cttm.cli", "study", "serve",
                               str(args.study), "--port", str(port)])
    url = f"http://127.0.0.1:{port}/"
    try:
        for _ in range(300):
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                time.sleep(0.1)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=args.chromium, headless=True,
                                        args=["--no-sandbox"])
            for i, participant in enumerate(plan.participants):
                threshold, unsure_below = RULES[i % len(RULES)]
                page = browser.new_context().new_page()
                page.goto(url)
                page.fill("#code", participant.code)
                page.check("#consent")
                page.click("#start")
                for n in range(len(participant.clips)):
                    if page.is_visible("#pause"):
                        page.click("#resume")
                    page.wait_for_selector("#answers[data-ready='1']", timeout=20_000)
                    clip = page.request.get(f"{url}api/clip?code={participant.code}").json()
                    page.keyboard.press(KEYS[decide(clip["stimulus"], threshold,
                                                    unsure_below)])
                    page.wait_for_function(
                        "n => document.querySelector('#progress-text').textContent"
                        ".startsWith(String(n) + ' /')", arg=n + 1, timeout=20_000)
                print(f"{participant.code}: {len(participant.clips)} clips answered")
                page.context.close()
            browser.close()
    finally:
        server.terminate()
        server.wait(timeout=10)


if __name__ == "__main__":
    main()
