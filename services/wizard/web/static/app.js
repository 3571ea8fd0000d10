// accessibot wizard console. Everything shown comes from the bus through the server; every
// text is inserted with textContent (never innerHTML), so a participant's words can never
// become markup or script. The Content-Security-Policy forbids inline script as well.
"use strict";

const MAX_TEXT = 2000;
const $ = (id) => document.getElementById(id);
const LEVEL_Y = { I: 1, II: 2, III: 3, IV: 4 };
const STATUS_TEXT = {
  sending: "sending", held: "HELD (link down)", pending: "pending", acknowledged: "acknowledged",
  not_delivered: "NOT DELIVERED", not_acknowledged: "NOT DELIVERED (no ack)", refused: "refused",
};

let ws = null;
let backoff = 500;
let idPrefix = "web";
const pageNonce = Math.random().toString(36).slice(2, 6);
let counter = 0;
const inputs = new Map();      // id -> {rec, cmd, known}
let timeline = [];
let markers = [];
let aliveCounts = {};
let sessionStatus = "-";
let role = "operator";         // the server's word (snapshot); an observer's page sends nothing
let scenarios = [];            // the server's scenario registry: {name, title, aliases, categories, study}

function newId() {
  counter += 1;
  return `${idPrefix}-p${pageNonce}-${String(counter).padStart(5, "0")}`;
}

function el(tag, cls, text) {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined && text !== null) e.textContent = String(text);
  return e;
}

// --- connection -------------------------------------------------------------------------
function connect() {
  const proto = location.protocol === "https:" ? "wss" : "ws";
  ws = new WebSocket(`${proto}://${location.host}/ws`);
  ws.binaryType = "arraybuffer";
  ws.onopen = () => { backoff = 500; setConn(true); if (listening) sendRaw({ type: "listen", on: true }); };
  ws.onclose = () => { setConn(false); setTimeout(connect, backoff); backoff = Math.min(backoff * 2, 5000); };
  ws.onerror = () => {};
  ws.onmessage = (ev) => {
    if (typeof ev.data === "string") onEvent(JSON.parse(ev.data));
    else onBinary(ev.data);
  };
}

function setConn(ok) {
  const c = $("conn");
  c.textContent = ok ? "console: connected" : "console: DISCONNECTED (reconnecting)";
  c.className = "pill " + (ok ? "ok" : "bad");
}

function sendRaw(obj) {
  if (!ws || ws.readyState !== WebSocket.OPEN) return false;
  ws.send(JSON.stringify(obj));
  return true;
}

// --- outbox -----------------------------------------------------------------------------
function submit(cmd, summary) {
  if (role !== "operator") { hint($("speech-hint"), "Read-only observer page: nothing is sent."); return null; }
  cmd.id = cmd.id || newId();
  const entry = { rec: { id: cmd.id, status: "sending", summary, reason: "", action: cmd.action || cmd.type }, cmd, known: false };
  inputs.set(cmd.id, entry);
  if (!sendRaw(cmd)) {
    entry.rec.status = "not_delivered";
    entry.rec.reason = "not delivered: the console is not connected to the wizard service";
  }
  renderOutbox();
  return entry;
}

function resend(id) {
  const entry = inputs.get(id);
  if (!entry) return;
  if (entry.known) {
    sendRaw({ type: "resend", target: id });
  } else if (sendRaw(entry.cmd)) {
    entry.rec.status = "sending"; entry.rec.reason = "";
  }
  renderOutbox();
}

function resendAll() {
  for (const [id, e] of inputs) {
    if (e.rec.status === "not_delivered" || e.rec.status === "not_acknowledged") resend(id);
  }
}

function renderOutbox() {
  const ol = $("outbox");
  ol.replaceChildren();
  const entries = [...inputs.values()].slice(-40).reverse();
  for (const { rec } of entries) {
    const li = el("li", "in " + rec.status);
    li.dataset.id = rec.id;
    li.dataset.status = rec.status;
    const t = el("time", "ts", clockText(rec.sent_s || rec.created_s));
    li.append(t);
    li.append(el("span", "st", STATUS_TEXT[rec.status] || rec.status));
    li.append(el("span", "sum", rec.summary || rec.action));
    if (rec.undone_by) li.append(el("span", "muted", " (undone)"));
    if (rec.reason) li.append(el("div", "reason", rec.reason));
    if (rec.status === "not_delivered" || rec.status === "not_acknowledged") {
      const b = el("button", "small", "Resend");
      b.type = "button";
      b.addEventListener("click", () => resend(rec.id));
      li.append(b);
    }
    ol.append(li);
  }
}

// --- events from the server --------------------------------------------------------------
function onEvent(ev) {
  switch (ev.type) {
    case "snapshot": onSnapshot(ev); break;
    case "input": onInput(ev.input); break;
    case "level": onLevel(ev.level, ev.point); break;
    case "action": onAction(ev.action); break;
    case "state": onState(ev.state); setCountdown(ev.state, ev.timeout_left_s); break;
    case "transcript": addTranscript(ev.line); break;
    case "alive": renderAlive(ev.alive); break;
    case "link": renderLink(ev.link); break;
    case "checklist": renderChecklist(ev.checks); break;
    case "plan": onPlan(ev); break;
    case "listen": $("audio-state").textContent = ev.on ? "listening" : "audio off"; break;
    case "error": onError(ev); break;
  }
}

function applyRole() {
  const observer = role !== "operator";
  document.body.classList.toggle("observer", observer);
  $("role").textContent = observer ? `${role} (read-only)` : role;
  $("role").className = "pill " + (observer ? "warn" : "");
  for (const e of document.querySelectorAll("button, input, select")) {
    if (e.id !== "listen") e.disabled = observer;
  }
}

function onSnapshot(s) {
  idPrefix = s.id_prefix || idPrefix;
  role = s.role || "operator";
  renderScenarios(s.scenarios || []);
  applyRole();
  setTranscript(s.transcript);
  setCountdown(s.state, s.timeout_left_s);
  renderAlive(s.alive || {});
  renderLink(s.link || {});
  for (const rec of s.inputs || []) onInput(rec, true);
  timeline = s.timeline || [];
  markers = s.markers || [];
  if (s.level) onLevel(s.level, null);
  for (const a of s.actions || []) onAction(a);
  if (s.state) onState(s.state);
  renderChecklist(s.checks || []);
  drawTimeline();
  renderOutbox();
}

// --- scenarios (names and titles come from the server's registry) --------------------------
function scenarioTitle(name) {
  const s = scenarios.find((x) => x.name === name);
  return s ? s.title : name;
}

function renderScenarios(list) {
  scenarios = list;
  const sel = $("order");
  const keep = sel.value;
  const study = scenarios.filter((s) => s.study).map((s) => s.name);
  const orders = [];
  for (let r = 0; r < study.length; r++) orders.push(study.slice(r).concat(study.slice(0, r)));
  for (const s of scenarios) orders.push([s.name]);
  sel.replaceChildren();
  const seen = new Set();
  for (const o of orders) {
    const value = o.join(",");
    if (seen.has(value)) continue;
    seen.add(value);
    const label = o.map(scenarioTitle).join(", ") + (o.length === 1 && study.length > 1 ? " only" : "");
    const opt = el("option", "", label);
    opt.value = value;
    sel.append(opt);
  }
  if (seen.has(keep)) sel.value = keep;
}

function showCategoryMeaning(name) {
  const s = scenarios.find((x) => x.name === name);
  const cats = (s && s.categories) || {};
  for (const b of document.querySelectorAll("button[data-cat]")) b.title = cats[b.dataset.cat] || "";
  const parts = Object.entries(cats).map(([k, v]) => `${k.replace("_", " ")}: ${v}`);
  $("cat-meaning").textContent = s && parts.length ? `${s.title} — ${parts.join("; ")}` : "";
}

function onInput(rec, quiet) {
  const entry = inputs.get(rec.id) || { cmd: null };
  entry.rec = rec;
  entry.known = true;
  inputs.set(rec.id, entry);
  markTranscript(rec.id, rec.status);
  if (rec.action === "marker" && rec.status !== "not_delivered" && !markers.some((m) => m.id === rec.id)) {
    markers.push({ id: rec.id, time_s: rec.sent_s || rec.created_s, text: rec.summary });
    drawTimeline();
  }
  if (!quiet) renderOutbox();
}

function onError(ev) {
  const entry = ev.ref ? inputs.get(ev.ref) : null;
  if (entry && !entry.known) {
    markTranscript(entry.rec.id, "refused");
    entry.rec.status = "refused";
    entry.rec.reason = ev.message;
    renderOutbox();
  }
  hint($("speech-hint"), ev.message);
}

function onLevel(level, point) {
  $("level").textContent = level.level;
  $("level").dataset.level = level.level;
  $("finer").textContent = `finer ${level.finer} / 12 (${level.method})`;
  const c = level.components;
  const rows = [
    ["lower trunk", `${c.lower_trunk}  ${c.lower_trunk_angle_deg.toFixed(0)}\u00b0`],
    ["upper trunk", `${c.upper_trunk}  ${c.upper_trunk_angle_deg.toFixed(0)}\u00b0`],
    ["lean", `${c.lean}  (toward ${c.lean_toward_deg.toFixed(0)}\u00b0, side ${c.lean_side_deg.toFixed(0)}\u00b0)`],
    ["arms", `${c.arms}  (offset ${(c.arms_offset_m * 100).toFixed(0)} cm)`],
  ];
  const tb = $("components");
  tb.replaceChildren();
  for (const [k, v] of rows) {
    const tr = el("tr");
    tr.append(el("th", "", k), el("td", "", v));
    tb.append(tr);
  }
  if (point) { timeline.push(point); if (timeline.length > 2000) timeline.shift(); drawTimeline(); }
}

function onAction(a) {
  $("utterance").textContent = a.silence ? "(silenced)" : (a.utterance || "(silent)");
  $("face").textContent = `${a.face}, ${a.valence}` + (a.gestures && a.gestures.length ? ` \u2014 ${a.gestures.join(", ")}` : "");
  $("rule").textContent = a.rule + (a.level ? ` (level ${a.level})` : "");
  if (a.scenario || a.stage) $("stage").textContent = `${a.scenario || "-"} / ${a.stage || "-"}`;
}

function onState(s) {
  sessionStatus = s.status;
  const el_ = $("session-status");
  el_.textContent = `session: ${s.status}` + (s.participant_id ? ` \u2014 ${s.participant_id} (${s.behaviour_type || "-"})` : "");
  el_.className = "pill " + ({ running: "ok", paused: "warn", emergency_stopped: "bad" }[s.status] || "");
  $("stage").textContent = `${s.scenario || "-"} / ${s.stage || "-"}`;
  showCategoryMeaning(s.scenario);
}

function renderAlive(counts) {
  aliveCounts = counts;
  const ul = $("alive");
  ul.replaceChildren();
  for (const s of ["sensor", "perception", "nisa", "behaviour"]) {
    const up = (counts[s] || 0) > 0;
    const li = el("li", "pill " + (up ? "ok" : "bad"), `${s} ${up ? "up" : "DOWN"}`);
    li.dataset.service = s;
    ul.append(li);
  }
}

function renderLink(link) {
  const p = $("link");
  p.textContent = link.up === false ? `robot link: DOWN since ${clockText(link.since_s)}`
    : link.up ? "robot link: up" : "robot link: ?";
  p.className = "pill " + (link.up === false ? "bad" : link.up ? "ok" : "");
  p.dataset.up = String(link.up);
  p.title = link.detail || "";
}

function renderChecklist(checks) {
  const ul = $("checklist");
  ul.replaceChildren();
  for (const c of checks) {
    const li = el("li", "check " + c.state);
    li.dataset.check = c.name;
    li.append(el("span", "mark", { ok: "\u2714", fail: "\u2718", unknown: "?" }[c.state]));
    li.append(el("span", "", c.label));
    li.append(el("div", "reason", c.detail));
    ul.append(li);
  }
}

function onPlan(p) {
  $("btype").value = p.behaviour_type;
  $("order").value = p.scenario_order.join(",");
  hint($("session-hint"), `session ${p.session}: ${p.behaviour_type}, ${p.scenario_order.join(" then ")}`, "info");
}

// --- inputs -----------------------------------------------------------------------------
function hint(node, text, kind) {
  node.textContent = text || "";
  node.className = "hint" + (kind === "info" ? " info" : "");
}

function checkText(text, what, node) {
  if (text.length > MAX_TEXT) {
    hint(node, `Not sent: ${what} is ${text.length} characters; the limit is ${MAX_TEXT}. Shorten it.`);
    return false;
  }
  return true;
}

function sendSpeech(category) {
  const box = $("speech");
  const text = box.value.trim();
  const h = $("speech-hint");
  if (!text && !category) {
    hint(h, "Nothing to send: type the participant's words, or press a category key (F1\u2013F4).");
    return;
  }
  if (!checkText(text, "the text", h)) return;
  hint(h, "");
  const label = category ? `[${category}] ` : "";
  submit({ type: "speech", transcript: text, category: category || null }, `${label}${text ? `"${text}"` : ""}`);
  box.value = "";
  box.focus();
}

function sendOperator(action, fields, summary) {
  return submit(Object.assign({ type: "operator", action }, fields || {}), summary || action);
}

function sendText(action, inputId, hintNode) {
  const box = $(inputId);
  const text = box.value.trim();
  if (!text) { hint(hintNode, action === "say" ? "Nothing to send: type what the robot should say." : "Nothing to send: type the marker's note."); return; }
  if (!checkText(text, "the text", hintNode)) return;
  hint(hintNode, "");
  sendOperator(action, { text }, `${action}: "${text}"`);
  box.value = "";
}

function startSession(ev) {
  ev.preventDefault();
  const pid = $("pid").value.trim();
  const h = $("session-hint");
  if (!/^[A-Za-z0-9_-]{1,64}$/.test(pid)) {
    hint(h, "Participant id: a pseudonym of letters, digits, _ or - (no spaces).");
    $("pid").focus();
    return;
  }
  hint(h, "");
  const order = $("order").value.split(",");
  sendOperator("session_start", {
    participant_id: pid, participant_name: $("pname").value.trim(),
    behaviour_type: $("btype").value, scenario_order: order,
  }, `session_start ${pid} ${$("btype").value} ${order.join(",")}`);
}

function emergencyStop() { sendOperator("emergency_stop", {}, "EMERGENCY STOP"); }

const CAT_KEYS = { F1: "positive", F2: "negative", F3: "no_response", F4: "repeat",
                   "1": "positive", "2": "negative", "3": "no_response", "4": "repeat" };

function toggleHold() {
  const action = timeoutHeld ? "timeout_release" : "timeout_hold";
  sendOperator(action, {}, timeoutHeld ? "release the no-response timeout" : "hold the no-response timeout");
}

function onKey(e) {
  if (role !== "operator") {  // an observer listens, nothing else
    if (e.altKey && e.code === "KeyL") { e.preventDefault(); toggleListen(); }
    return;
  }
  if (e.key === "Escape") { e.preventDefault(); emergencyStop(); return; }
  const fkey = /^F[1-4]$/.test(e.key) && !e.altKey && !e.ctrlKey;
  const altDigit = e.altKey && !e.ctrlKey && /^Digit[1-4]$/.test(e.code);
  if (fkey || altDigit) {
    e.preventDefault();
    sendSpeech(CAT_KEYS[fkey ? e.key : e.code.slice(5)]);
    return;
  }
  if (!e.altKey || e.ctrlKey) return;
  const actions = {
    KeyT: () => $("speech").focus(), KeyS: () => $("say").focus(), KeyM: () => $("mark").focus(),
    KeyU: () => undo(), KeyR: () => resendAll(), KeyL: () => toggleListen(), KeyH: () => toggleHold(),
    KeyP: () => (sessionStatus === "paused" ? sendOperator("resume") : sendOperator("pause")),
  };
  const fn = actions[e.code];
  if (fn) { e.preventDefault(); fn(); }
}

function undo() { submit({ type: "undo" }, "undo last input"); }

function init() {
  renderAlive({});
  drawTimeline();
  $("speech-form").addEventListener("submit", (e) => { e.preventDefault(); sendSpeech(null); });
  for (const b of document.querySelectorAll("button.cat")) b.addEventListener("click", () => sendSpeech(b.dataset.cat));
  $("say-form").addEventListener("submit", (e) => { e.preventDefault(); sendText("say", "say", $("speech-hint")); });
  $("mark-form").addEventListener("submit", (e) => { e.preventDefault(); sendText("marker", "mark", $("speech-hint")); });
  $("undo").addEventListener("click", undo);
  $("resend-all").addEventListener("click", resendAll);
  $("estop").addEventListener("click", emergencyStop);
  $("session-form").addEventListener("submit", startSession);
  $("pause").addEventListener("click", () => sendOperator("pause"));
  $("resume").addEventListener("click", () => sendOperator("resume"));
  $("stop").addEventListener("click", () => sendOperator("stop"));
  $("voice-test").addEventListener("click", () => sendRaw({ type: "voice_test" }));
  $("listen").addEventListener("click", toggleListen);
  $("hold").addEventListener("click", toggleHold);
  $("plan").addEventListener("click", () => sendRaw({ type: "plan", index: Number($("pindex").value), session: Number($("psession").value) }));
  document.addEventListener("keydown", onKey, true);
  setInterval(drawTimeline, 5000);
  setInterval(renderCountdown, 200);
  connect();
}

document.addEventListener("DOMContentLoaded", init);
