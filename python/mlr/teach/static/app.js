// mlr teach: the page. State and frames come from the station over one WebSocket;
// commands go back on it. window.mlr holds what the page measured (for tests and the
// benchmark): frames received, key-press-to-step latencies, the last state, errors.
"use strict";

const FRAME = { CAMERA: 1, MATCH: 2, BROWSE: 3, MEAN: 4, EIGEN: 5 };
const $ = (id) => document.getElementById(id);
const stats = { frames: 0, frameTimes: [], latencies: [], state: null, errors: [], recordings: null,
                sample: null, role: null, open: false };
window.mlr = stats;

let ws = null;
let seq = Date.now() * 1000;  // grows across reloads, so a new page's commands are never taken for old ones
let pending = null;          // {seq, at}: the newest command not yet seen applied
const held = new Set();      // drive keys held down
let joystick = null;         // {x, y} in [-1, 1] while dragged
let forkInput = 0;           // -1, 0, +1
let gamepadCommand = null;
let lastSent = "";
let lastSentAt = 0;
let mode = "drive";

function send(message) {
  if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(message));
}

let shownError = "";
function showError(text) {
  const box = $("error");
  if (!text) { box.classList.add("hidden"); shownError = ""; return; }
  if (text === shownError) return;
  shownError = text;
  box.textContent = text;
  box.classList.remove("hidden");
  stats.errors.push(text);
  if (stats.errors.length > 100) stats.errors.shift();
}

function setImage(id, bytes, type) {
  const img = $(id);
  const url = URL.createObjectURL(new Blob([bytes], { type }));
  const old = img.dataset.url;
  img.dataset.url = url;
  img.src = url;
  if (old) URL.revokeObjectURL(old);  // the element holds the new one; the old one is freed at once
}

function onFrame(buffer) {
  const bytes = new Uint8Array(buffer);
  const tag = bytes[0];
  if (tag === FRAME.CAMERA) {
    stats.frames += 1;
    stats.frameTimes.push(performance.now());
    if (stats.frameTimes.length > 200) stats.frameTimes.shift();
    setImage("camera", bytes.subarray(1), "image/jpeg");
  } else if (tag === FRAME.MATCH) {
    setImage("match", bytes.subarray(1), "image/jpeg");
  } else if (tag === FRAME.BROWSE) {
    setImage("browse-image", bytes.subarray(1), "image/jpeg");
  } else if (tag === FRAME.MEAN) {
    setImage("mean", bytes.subarray(1), "image/png");
    $("eigenimages").innerHTML = "";
  } else if (tag === FRAME.EIGEN) {
    const index = bytes[1];
    let img = document.getElementById("eigen-" + index);
    if (!img) {
      const fig = document.createElement("figure");
      img = document.createElement("img");
      img.id = "eigen-" + index;
      const cap = document.createElement("figcaption");
      cap.textContent = "u" + (index + 1);
      fig.append(img, cap);
      $("eigenimages").append(fig);
    }
    setImage(img.id, bytes.subarray(2), "image/png");
  }
}

const fmt = (v, d = 2) => (v === null || v === undefined || Number.isNaN(v)) ? "-" : Number(v).toFixed(d);

function renderIR(ir) {
  const names = ["front", "l", "ll", "lll", "rear", "rrr", "rr", "r"];
  const box = $("ir");
  if (box.children.length !== 3 * ir.length) {
    box.innerHTML = "";
    ir.forEach((_, i) => {
      const name = document.createElement("span"); name.textContent = names[i] || i;
      const bar = document.createElement("div"); bar.className = "bar"; bar.id = "ir-bar-" + i;
      const value = document.createElement("span"); value.id = "ir-value-" + i;
      box.append(name, bar, value);
    });
  }
  ir.forEach((v, i) => {
    $("ir-bar-" + i).style.width = Math.min(100, (100 * v) / 5) + "%";
    $("ir-value-" + i).textContent = fmt(v);
  });
}

function renderRecognition(r) {
  const body = $("metrics").querySelector("tbody");
  for (const [name, m] of Object.entries(r.metrics)) {
    let tr = document.getElementById("metric-" + name);
    if (!tr) {
      tr = document.createElement("tr");
      tr.id = "metric-" + name;
      for (let i = 0; i < 6; i++) tr.append(document.createElement("td"));
      body.append(tr);
    }
    tr.className = r.consensus !== null && m.sample === r.consensus ? "chosen" : "";
    [name, m.sample, fmt(m.score, 4), m.recording, m.index, fmt(m.time_stamp, 1)].forEach((v, i) => {
      tr.children[i].textContent = v;
    });
  }
  $("agreement").textContent = r.agreement + " of 4";
  $("reason").textContent = r.reason;
  $("novelty").textContent = fmt(r.novelty, 3);
  $("threshold").textContent = fmt(r.threshold, 2);
  const meter = $("novelty-meter");
  if (r.threshold && Number.isFinite(r.threshold)) meter.max = 1.5 * r.threshold;
  meter.value = r.novelty || 0;
  $("watch-line").classList.toggle("hidden", !r.watch);
  if (r.watch) {
    const near = r.watch.clearance === null ? "" : `, reads ${fmt(r.watch.reading, 2)} (stops below ${fmt(r.watch.clearance, 2)})`;
    $("watch").textContent = `${r.watch.value} off by ${fmt(r.watch.discrepancy, 2)} against ${fmt(r.watch.threshold, 1)}${near}`;
  }
  $("sent").textContent = r.output.map((v) => fmt(v)).join(", ");
  $("match-where").textContent = r.match
    ? `${r.match.recording} #${r.match.index} at ${fmt(r.match.time_stamp, 1)} s` : "none (no agreement)";
}

function onState(s) {
  stats.state = s;
  mode = s.mode;
  document.body.classList.toggle("mode-auto", s.mode === "auto");
  if (s.episode_end) pending = null;  // no step is taken until a reset: nothing to measure
  if (pending && s.command_seq >= pending.seq) {
    stats.latencies.push(performance.now() - pending.at);
    pending = null;
  }
  if (!s.driven && stats.open && performance.now() - (stats.claimedAt || 0) > 1000) {
    stats.claimedAt = performance.now();  // nobody drives (the driver left): this page may
    send({ type: "claim" });
  }
  $("role").textContent = s.driver ? "you drive" : "watching";
  $("mode").textContent = s.mode + (s.help ? " (needs help)" : "");
  $("task").textContent = `${s.task}, ${s.size[1]} x ${s.size[0]}, seed ${s.seed}`;
  if (!stats.configured) {  // the selectors start at what the station runs
    stats.configured = true;
    $("task-select").value = s.task;
    const size = `${s.size[0]}x${s.size[1]}`;
    if (![...$("size-select").options].some((o) => o.value === size)) {
      const o = document.createElement("option"); o.value = size; o.textContent = `${s.size[1]} x ${s.size[0]}`;
      $("size-select").append(o);
    }
    $("size-select").value = size;
  }
  $("step").textContent = `${s.step} / ${fmt(s.time, 1)} s`;
  $("pose").textContent = s.pose.map((v) => fmt(v)).join(", ");
  $("fork").textContent = fmt(s.fork, 3) + " m";
  $("command").textContent = s.command.map((v) => fmt(v)).join(", ");
  $("stage").textContent = s.info.stage !== undefined ? `${s.info.stage} (progress ${fmt(s.info.progress)})` : "-";
  renderIR(s.ir);
  const rec = s.recording;
  $("record").textContent = rec.active ? "stop recording" : "start recording";
  $("record-status").textContent = rec.active
    ? `recording ${rec.last}: ${rec.samples} samples at ${fmt(rec.rate_hz, 1)} Hz`
    : (rec.last ? `last recording ${rec.last}: ${rec.samples} samples` : "not recording") + (rec.error ? ` — ${rec.error}` : "");
  const banner = $("banner");
  const text = s.help ? "The robot stopped: it does not recognise this place. Take over, or press STOP."
    : s.message;
  banner.textContent = text || "";
  banner.classList.toggle("hidden", !text);
  const reply = stats.reply && performance.now() - stats.reply.at < 8000 ? stats.reply.text : "";
  showError(s.error || reply || (stats.role && stats.role.error && !s.driver ? stats.role.error : ""));
  const learn = s.learn;
  $("learn-progress").value = learn.running ? (learn.stage === "learning" ? 0.5 + 0.5 * learn.fraction : 0.5 * learn.fraction) : (learn.stage === "done" ? 1 : 0);
  $("learn-status").textContent = learn.error ? "failed: " + learn.error : (learn.stage || "");
  $("learn").disabled = learn.running;
  $("model-status").textContent = s.model
    ? `model: ${s.model.samples} samples, ${s.model.n_components} components (${s.model.path})` : "no model yet";
  $("auto").textContent = s.mode === "auto" ? "stop the model" : "let the model drive";
  $("takeover").textContent = s.took_over ? "yes" : "no";
  $("corrections").textContent = s.corrections;
  if (s.recognition) renderRecognition(s.recognition);
  if (s.learned && JSON.stringify(s.learned) !== stats.learnedKey) {
    stats.learnedKey = JSON.stringify(s.learned);
    stats.learned = s.learned;
    onLearned(s.learned);
  }
  const times = stats.frameTimes;
  if (times.length > 10) {
    const fps = (times.length - 1) / ((times[times.length - 1] - times[0]) / 1000);
    $("fps").textContent = fmt(fps, 1) + " frames/s";
  }
}

function onLearned(result) {
  $("learned").classList.remove("hidden");
  $("learned-summary").textContent = `${result.n_components} components keep ${fmt(100 * result.retained_variance, 1)} % ` +
    `of the variance of ${result.samples} samples (learned in ${fmt(result.seconds, 2)} s)`;
  const canvas = $("spectrum");
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const values = result.explained;
  const w = canvas.width / Math.max(values.length, 1);
  const top = Math.max(...values, 1e-12);
  let cumulative = 0;
  ctx.fillStyle = "#5b8def";
  values.forEach((v, i) => {
    const h = (canvas.height - 20) * (v / top);
    ctx.fillRect(i * w + 1, canvas.height - h, Math.max(w - 2, 1), h);
  });
  ctx.strokeStyle = "#d93636";
  ctx.beginPath();
  values.forEach((v, i) => {
    cumulative += v;
    const y = canvas.height - (canvas.height - 20) * cumulative;
    if (i === 0) ctx.moveTo(i * w + w / 2, y); else ctx.lineTo(i * w + w / 2, y);
  });
  ctx.stroke();
  ctx.fillStyle = "#1d2330";
  ctx.fillText("explained variance per component (bars) and retained (line)", 4, 12);
}

function onMessage(event) {
  if (typeof event.data !== "string") { onFrame(event.data); return; }
  const m = JSON.parse(event.data);
  if (m.type === "state") onState(m);
  else if (m.type === "error") { stats.reply = { text: m.error, at: performance.now() }; showError(m.error); }
  else if (m.type === "role") { stats.role = m; if (m.error) showError(m.error); }
  else if (m.type === "recordings") onRecordings(m.recordings);
  else if (m.type === "sample") onSample(m);
}

function connect() {
  ws = new WebSocket(`ws://${location.host}/ws`);
  ws.binaryType = "arraybuffer";
  ws.onopen = () => { stats.open = true; $("connection").textContent = "connected"; send({ type: "claim" }); send({ type: "recordings" }); };
  ws.onclose = () => { stats.open = false; $("connection").textContent = "disconnected"; setTimeout(connect, 1000); };
  ws.onmessage = onMessage;
}

// ---- commands: keyboard, joystick, gamepad ----

const KEYS = { ArrowUp: "up", KeyW: "up", ArrowDown: "down", KeyS: "down", ArrowLeft: "left", KeyA: "left",
               ArrowRight: "right", KeyD: "right" };
let fast = false;

function currentCommand() {
  let linear = 0, angular = 0, source = null;
  if (joystick) { linear = -joystick.y; angular = -joystick.x; source = "joystick"; }
  else if (held.size) {
    const k = fast ? 1 : 2 / 3;
    linear = k * ((held.has("up") ? 1 : 0) - (held.has("down") ? 1 : 0));
    angular = (held.has("left") ? 0.6 : 0) - (held.has("right") ? 0.6 : 0);
    source = "keys";
  } else if (gamepadCommand) { ({ linear, angular } = gamepadCommand); source = "gamepad"; }
  const fork = forkInput || (gamepadCommand ? gamepadCommand.fork : 0);
  const active = source !== null || fork !== 0;
  return { linear: clamp(linear), angular: clamp(angular), fork, takeover: mode === "auto" && active, active };
}

const clamp = (v) => Math.max(-1, Math.min(1, v));

function sendCommand(force) {
  const c = currentCommand();
  const key = JSON.stringify([c.linear, c.angular, c.fork, c.takeover]);
  const now = performance.now();
  if (!force && key === lastSent && (!c.active || now - lastSentAt < 200)) return;
  seq += 1;
  if (key !== lastSent) pending = { seq, at: now };
  lastSent = key;
  lastSentAt = now;
  send({ type: "command", linear: c.linear, angular: c.angular, fork: c.fork, takeover: c.takeover, seq });
}

const FORM = new Set(["INPUT", "SELECT", "TEXTAREA"]);
document.addEventListener("keydown", (e) => {
  if (FORM.has(e.target.tagName)) return;  // typing a seed or scrubbing a recording is not driving
  fast = e.shiftKey;
  if (e.code === "Space") { e.preventDefault(); if (!e.repeat) stop(); return; }
  if (e.code === "KeyR") forkInput = 1;
  else if (e.code === "KeyF") forkInput = -1;
  else if (KEYS[e.code]) held.add(KEYS[e.code]);
  else return;
  e.preventDefault();
  sendCommand(false);
});
document.addEventListener("keyup", (e) => {
  if (FORM.has(e.target.tagName) && !held.size && !forkInput) return;
  fast = e.shiftKey;
  if (e.code === "KeyR" || e.code === "KeyF") forkInput = 0;
  else if (KEYS[e.code]) held.delete(KEYS[e.code]);
  else return;
  sendCommand(false);
});
window.addEventListener("blur", () => { held.clear(); forkInput = 0; joystick = null; sendCommand(true); });

function setupJoystick() {
  const pad = $("joystick"), knob = $("knob");
  const move = (e) => {
    const r = pad.getBoundingClientRect();
    let x = (e.clientX - r.left) / (r.width / 2) - 1, y = (e.clientY - r.top) / (r.height / 2) - 1;
    const n = Math.hypot(x, y);
    if (n > 1) { x /= n; y /= n; }
    joystick = { x, y };
    knob.style.left = (r.width / 2) * (1 + x) - 22 + "px";
    knob.style.top = (r.height / 2) * (1 + y) - 22 + "px";
    sendCommand(false);
  };
  pad.addEventListener("pointerdown", (e) => { pad.setPointerCapture(e.pointerId); move(e); });
  pad.addEventListener("pointermove", (e) => { if (joystick) move(e); });
  const release = () => { joystick = null; knob.style.left = "48px"; knob.style.top = "48px"; sendCommand(false); };
  pad.addEventListener("pointerup", release);
  pad.addEventListener("pointercancel", release);
}

function pollGamepad() {
  const pads = navigator.getGamepads ? Array.from(navigator.getGamepads()).filter(Boolean) : [];
  if (pads.length) {
    const g = pads[0];
    const dead = (v) => (Math.abs(v) < 0.12 ? 0 : v);
    const linear = -dead(g.axes[1] || 0), angular = -dead(g.axes[0] || 0);
    const up = g.buttons[12] && g.buttons[12].pressed, down = g.buttons[13] && g.buttons[13].pressed;
    const fork = up ? 1 : down ? -1 : 0;
    gamepadCommand = (linear || angular || fork) ? { linear, angular, fork } : null;
    $("gamepad-status").textContent = "gamepad: " + g.id;
    const stopPressed = Boolean(g.buttons[1] && g.buttons[1].pressed);
    if (stopPressed && !stats.gamepadStop) stop();  // on the press, not on every frame it is held
    stats.gamepadStop = stopPressed;
  } else gamepadCommand = null;
  sendCommand(false);
  requestAnimationFrame(pollGamepad);
}

function stop() {
  held.clear(); forkInput = 0; joystick = null;
  send({ type: "stop" });
  sendCommand(true);
}

// ---- the recording browser ----

function onRecordings(list) {
  stats.recordings = list;
  const select = $("recordings");
  const chosen = select.value;
  select.innerHTML = "";
  for (const r of list) {
    const o = document.createElement("option");
    o.value = r.recording;
    o.textContent = `${r.recording} (${r.samples} samples, ${r.kind})`;
    o.dataset.samples = r.samples;
    select.append(o);
  }
  if (chosen) select.value = chosen;
  selectRecording();
}

function selectRecording() {
  const o = $("recordings").selectedOptions[0];
  if (!o) return;
  const scrub = $("scrub");
  scrub.max = Math.max(0, Number(o.dataset.samples) - 1);
  if (Number(scrub.value) > Number(scrub.max)) scrub.value = scrub.max;
  browse();
}

function browse() {
  const o = $("recordings").selectedOptions[0];
  if (!o || Number(o.dataset.samples) === 0) return;
  send({ type: "browse", recording: o.value, index: Number($("scrub").value) });
}

function onSample(m) {
  stats.sample = m;
  $("scrub-index").textContent = `sample ${m.index} of ${m.samples}`;
  const body = $("values").querySelector("tbody");
  body.innerHTML = "";
  for (const [k, v] of Object.entries(m.values)) {
    const tr = document.createElement("tr");
    const th = document.createElement("th"); th.textContent = k;
    const td = document.createElement("td"); td.textContent = Array.isArray(v) ? v.map((x) => fmt(x, 3)).join(", ") : fmt(v, 2);
    tr.append(th, td); body.append(tr);
  }
}

// ---- buttons and tabs ----

function setupControls() {
  document.querySelectorAll(".tab").forEach((tab) => tab.addEventListener("click", () => {
    document.querySelectorAll(".tab").forEach((t) => t.classList.toggle("active", t === tab));
    document.querySelectorAll(".tabpanel").forEach((p) => p.classList.toggle("hidden", p.dataset.panel !== tab.dataset.tab));
    if (tab.dataset.tab === "browse") send({ type: "recordings" });
  }));
  $("stop").addEventListener("click", stop);
  $("record").addEventListener("click", () => {
    const active = stats.state && stats.state.recording.active;
    send({ type: "record", on: !active, rate_hz: Number($("rate").value) || 10 });
  });
  $("reset").addEventListener("click", () => {
    const [height, width] = $("size-select").value.split("x").map(Number);
    send({ type: "reset", seed: Math.max(0, Math.floor(Number($("seed").value) || 0)), task: $("task-select").value,
           height, width });
  });
  $("learn").addEventListener("click", () => send({ type: "learn", inputs: $("inputs").value }));
  $("auto").addEventListener("click", () => send({ type: "mode", mode: mode === "auto" ? "drive" : "auto" }));
  $("fork-up").addEventListener("pointerdown", () => { forkInput = 1; sendCommand(false); });
  $("fork-down").addEventListener("pointerdown", () => { forkInput = -1; sendCommand(false); });
  for (const id of ["fork-up", "fork-down"]) {
    $(id).addEventListener("pointerup", () => { forkInput = 0; sendCommand(false); });
    $(id).addEventListener("pointerleave", () => { forkInput = 0; sendCommand(false); });
  }
  $("refresh").addEventListener("click", () => send({ type: "recordings" }));
  $("recordings").addEventListener("change", selectRecording);
  $("scrub").addEventListener("input", browse);
}

setupControls();
setupJoystick();
connect();
requestAnimationFrame(pollGamepad);
