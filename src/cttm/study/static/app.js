// The observer study page: consent and code, then clip after clip. Every answer is sent
// and stored before the next clip is asked for; the server decides which clip is current,
// so a reload or a restarted server resumes where the participant was.
"use strict";

const $ = (id) => document.getElementById(id);
const state = { code: null, clip: null, ready: false, sending: false, pausedAt: 0,
                breakEvery: 0, playbackRate: 1, frame: null };

function show(section) {
  for (const id of ["welcome", "trial", "pause", "done"]) $(id).hidden = id !== section;
}

function message(text) {
  $("message").textContent = text || "";
  $("message").hidden = !text;
}

async function call(method, url, body) {
  const options = { method, headers: { "Accept": "application/json" } };
  if (body !== undefined) {
    options.headers["Content-Type"] = "application/json";
    options.body = JSON.stringify(body);
  }
  let response;
  try {
    response = await fetch(url, options);
  } catch (err) {
    throw new Error("The study server cannot be reached; your answers so far are saved. " +
                    "Reload the page when it is running again.");
  }
  const data = await response.json().catch(() => ({}));
  if (!response.ok) {
    const err = new Error(data.error || `The server answered ${response.status}.`);
    err.status = response.status;
    throw err;
  }
  return data;
}

function progress(p) {
  $("progress").hidden = false;
  $("progress-fill").style.width = `${(100 * p.answered / p.total).toFixed(1)}%`;
  $("progress-text").textContent = `${p.answered} / ${p.total}`;
}

async function start(code, consent) {
  const p = await call("POST", "/api/session", { code, consent });
  if (!p.consented) {  // a stored code whose consent was never given
    sessionStorage.removeItem("cttm-study-code");
    show("welcome");
    return;
  }
  state.code = code;
  sessionStorage.setItem("cttm-study-code", code);
  await next();
}

async function next() {
  const data = await call("GET", `/api/clip?code=${encodeURIComponent(state.code)}`);
  progress(data);
  if (data.finished) {
    sessionStorage.removeItem("cttm-study-code");
    $("done-text").textContent = `All ${data.total} clips are answered. Thank you! You may ` +
                                 "close this page.";
    show("done");
    return;
  }
  state.clip = data;
  if (data.break_before && !state.rested) {
    show("pause");
    $("resume").focus();
    return;
  }
  state.rested = false;
  play(data);
}

function setReady(ready) {
  state.ready = ready;
  $("answers").dataset.ready = ready ? "1" : "0";
  for (const b of document.querySelectorAll("#answers button")) b.disabled = !ready;
}

function play(data) {
  show("trial");
  setReady(false);
  $("status").textContent = "Watch…";
  $("trial").dataset.clip = data.clip;
  const s = data.stimulus;
  const video = $("video");
  $("figure").hidden = s.mode !== "figure";
  video.hidden = s.mode !== "video";
  // A video is the whole stimulus (as the paper's observers saw it): no traces beside it,
  // which would run on the page's clock rather than the video's.
  $("traces").hidden = s.mode === "video";
  cancelAnimationFrame(state.frame);
  if (s.mode === "video") {
    video.src = `/api/clip/${encodeURIComponent(data.clip)}/video?code=` +
                encodeURIComponent(state.code);
    video.defaultPlaybackRate = state.playbackRate;  // loading resets playbackRate to it
    video.playbackRate = state.playbackRate;
    video.onloadedmetadata = () => {
      video.currentTime = s.start_s;
      video.play().catch(() => {});
      const watch = () => {
        if (video.currentTime >= s.stop_s || video.ended) {
          video.pause();
          paused();
        } else {
          state.frame = requestAnimationFrame(watch);
        }
      };
      state.frame = requestAnimationFrame(watch);
    };
    return;
  }
  const rate = s.sample_rate_hz * state.playbackRate;
  const t0 = performance.now();
  const tick = (now) => {
    const shown = Math.min(s.n_shown, 1 + Math.floor((now - t0) / 1000 * rate));
    if (s.mode === "figure") drawFigure(s, shown - 1);
    drawTraces(s, shown);
    if (shown >= s.n_shown && (now - t0) / 1000 >= s.n_shown / rate) {
      if (s.mode !== "video") paused();
    } else {
      state.frame = requestAnimationFrame(tick);
    }
  };
  state.frame = requestAnimationFrame(tick);
}

function paused() {
  $("status").textContent = "Paused. Does the person keep the turn or give it?";
  state.pausedAt = performance.now();
  setReady(true);
}

async function answer(choice) {
  if (!state.ready || state.sending) return;  // before the pause, or already sent
  state.sending = true;
  setReady(false);
  const responseMs = performance.now() - state.pausedAt;
  try {
    await call("POST", "/api/answer", { code: state.code, clip: state.clip.clip, answer: choice,
                                         response_ms: Math.round(responseMs * 10) / 10 });
    message("");
    await next();
  } catch (err) {
    message(err.message);
    if (err.status === 409) {
      // This clip was answered already (say, in another tab): the server knows which clip
      // is current now.
      try { await next(); } catch (again) { message(again.message); }
    } else {
      // The clip stays on screen: the answer can be sent again once the cause is fixed.
      setReady(true);
    }
  } finally {
    state.sending = false;
  }
}

// -- drawing --------------------------------------------------------------------------
const nurseSide = 1;  // the nurse stands to the figure's right (positive head yaw)

function drawFigure(s, i) {
  const c = $("figure").getContext("2d");
  const f = s.figure;
  const v = (role) => f[role][Math.max(0, i)];
  c.clearRect(0, 0, 360, 360);
  c.fillStyle = "#888"; c.font = "14px sans-serif";
  c.fillText("nurse →", 285, 30);
  c.fillText("table", 20, 345);
  c.fillStyle = "#d8d8d0"; c.fillRect(0, 300, 360, 12);
  const lean = Math.max(-0.5, Math.min(0.5, v("lean_x") * 4));  // rad, drawn ×4
  const hip = { x: 170, y: 290 };
  const neck = { x: hip.x + 130 * Math.sin(lean), y: hip.y - 130 * Math.cos(lean) };
  c.strokeStyle = "#333"; c.lineWidth = 7; c.lineCap = "round";
  line(c, hip, neck);
  // Arms: shoulders to hands; the hands move with the recorded hand positions (×600 px/m).
  for (const side of [-1, 1]) {
    const key = side < 0 ? "left" : "right";
    const shoulder = { x: neck.x + 38 * side, y: neck.y + 12 };
    const hand = { x: shoulder.x + 20 * side + 600 * v(`${key}_hand_x_m`),
                   y: shoulder.y + 110 - 600 * v(`${key}_hand_y_m`) };
    const elbow = { x: (shoulder.x + hand.x) / 2 + 18 * side, y: (shoulder.y + hand.y) / 2 + 10 };
    c.lineWidth = 5;
    line(c, { x: neck.x, y: neck.y + 12 }, shoulder);
    line(c, shoulder, elbow);
    line(c, elbow, hand);
    if (side > 0) {  // the forearm's roll (Myo): a tilted hand marker
      c.save(); c.translate(hand.x, hand.y); c.rotate(v("forearm_roll_rad"));
      c.fillStyle = "#555"; c.fillRect(-12, -4, 24, 8); c.restore();
    }
  }
  // Head: a turn of the face (yaw, drawn ×2) moves the eyes and nose sideways.
  const head = { x: neck.x + 4 * Math.sin(lean), y: neck.y - 36 };
  const yaw = Math.max(-1.2, Math.min(1.2, 2 * v("head_yaw_deg") * Math.PI / 180)) * nurseSide;
  const pitch = Math.max(-0.6, Math.min(0.6, v("head_pitch_deg") * Math.PI / 180));
  c.lineWidth = 3; c.fillStyle = "#f1d9c0";
  c.beginPath(); c.arc(head.x, head.y, 28, 0, 2 * Math.PI); c.fill(); c.stroke();
  const dx = 28 * Math.sin(yaw), dy = 10 * Math.sin(pitch);
  c.fillStyle = "#333";
  for (const e of [-9, 9]) {
    c.beginPath(); c.arc(head.x + dx * 0.8 + e * Math.cos(yaw), head.y - 5 + dy, 3, 0,
                         2 * Math.PI); c.fill();
  }
  c.beginPath(); c.moveTo(head.x + dx * 0.9, head.y + 2 + dy);
  c.lineTo(head.x + dx * 1.15, head.y + 9 + dy); c.stroke();
  const speaking = v("speech") > s.speech_threshold;
  if (speaking) {
    c.fillStyle = "#fff"; c.strokeStyle = "#333"; c.lineWidth = 2;
    c.beginPath(); c.roundRect(head.x + 34, head.y - 62, 110, 32, 10); c.fill(); c.stroke();
    c.fillStyle = "#000"; c.font = "bold 15px sans-serif";
    c.fillText("(speaking)", head.x + 48, head.y - 41);
  }
  $("figure").dataset.speaking = speaking ? "1" : "0";
}

function line(c, a, b) {
  c.beginPath(); c.moveTo(a.x, a.y); c.lineTo(b.x, b.y); c.stroke();
}

function drawTraces(s, shown) {
  const canvas = $("traces");
  const c = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height;
  const left = 150, lanes = s.channels.length, lane = (h - 20) / lanes;
  c.clearRect(0, 0, w, h);
  c.font = "12px sans-serif";
  for (let k = 0; k < lanes; k++) {
    const top = 10 + k * lane;
    c.fillStyle = "#555"; c.fillText(s.channels[k], 4, top + lane / 2 + 4);
    c.strokeStyle = "#e4e4e4"; c.lineWidth = 1;
    line(c, { x: left, y: top + lane - 4 }, { x: w - 6, y: top + lane - 4 });
    c.strokeStyle = "#1f5fa8"; c.lineWidth = 2; c.beginPath();
    for (let i = 0; i < shown; i++) {
      const x = left + (w - 6 - left) * (i + 0.5) / s.axis_samples;
      const y = top + lane - 4 - (lane - 8) * s.traces[i][k];
      if (i === 0) c.moveTo(x, y); else c.lineTo(x, y);
    }
    c.stroke();
  }
}

// -- wiring ---------------------------------------------------------------------------
document.addEventListener("DOMContentLoaded", async () => {
  try {
    const study = await call("GET", "/api/study");
    $("title").textContent = study.title;
    $("instructions").textContent = study.instructions;
    $("consent-text").textContent = study.consent;
    state.playbackRate = study.playback_rate;
    if (study.closed) {
      message(`This study was closed on ${study.closed}; no more answers are taken.`);
      return;
    }
    const stored = sessionStorage.getItem("cttm-study-code");
    if (stored) await start(stored, false);
    else show("welcome");
  } catch (err) {
    message(err.message);
    show("welcome");
  }
});

$("start-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const code = $("code").value.trim();
  if (!$("consent").checked) {
    message("Please tick the consent box to take part.");
    return;
  }
  try {
    message("");
    await start(code, true);
  } catch (err) {
    message(err.message);
  }
});

for (const b of document.querySelectorAll("#answers button")) {
  b.addEventListener("click", () => answer(b.dataset.answer));
}

document.addEventListener("keydown", (event) => {
  if ($("trial").hidden || event.repeat) return;
  const choice = { k: "keep", g: "give", n: "unsure" }[event.key.toLowerCase()];
  if (choice) { event.preventDefault(); answer(choice); }
});

$("resume").addEventListener("click", async () => {
  state.rested = true;
  try { await next(); } catch (err) { message(err.message); }
});
