// The transcript of both sides (what the operator typed for the participant, what the robot
// said), timestamped and scrolling, and the countdown to behaviour's no-response timeout.
// Loaded before app.js, which calls these functions; every text goes in with textContent.
"use strict";

const TRANSCRIPT_MAX = 500;
let countdownEnd = null;   // performance.now() seconds when the timeout fires; null = not armed
let timeoutHeld = false;

function nowS() { return performance.now() / 1000; }

// HH:MM:SS on the operator's clock (times are the wizard's, s since the Unix epoch)
function clockText(t) {
  if (t === null || t === undefined) return "--:--:--";
  const d = new Date(t * 1000);
  return [d.getHours(), d.getMinutes(), d.getSeconds()].map((n) => String(n).padStart(2, "0")).join(":");
}

function transcriptLine(line) {
  const li = document.createElement("li");
  li.className = "line " + line.who;
  li.dataset.who = line.who;
  li.dataset.id = line.id;
  li.dataset.seq = line.seq;
  const known = line.who === "participant" ? inputs.get(line.id) : null;  // app.js's outbox
  if (known) li.dataset.status = known.rec.status;
  const time = document.createElement("time");
  time.className = "ts";
  time.dateTime = new Date(line.time_s * 1000).toISOString();
  time.textContent = clockText(line.time_s);
  const who = document.createElement("span");
  who.className = "who";
  who.textContent = line.who === "robot" ? "robot" : "participant";
  const text = document.createElement("span");
  text.className = "text";
  text.textContent = (line.category ? `[${line.category}] ` : "") + (line.text || "");
  li.append(time, who, text);
  return li;
}

function addTranscript(line) {
  const ol = document.getElementById("transcript");
  if (ol.querySelector(`li[data-id="${CSS.escape(line.id)}"][data-who="${line.who}"]`)) return;
  // follow the newest line unless the operator scrolled up to read
  const atBottom = ol.scrollTop + ol.clientHeight >= ol.scrollHeight - 8;
  // in seq order: a fast reply's event can overtake the input it answers
  const li = transcriptLine(line);
  let next = null;
  for (let n = ol.lastElementChild; n && Number(n.dataset.seq) > line.seq; n = n.previousElementSibling) next = n;
  ol.insertBefore(li, next);
  while (ol.children.length > TRANSCRIPT_MAX) ol.firstElementChild.remove();
  if (atBottom) ol.scrollTop = ol.scrollHeight;
}

function setTranscript(lines) {
  const ol = document.getElementById("transcript");
  ol.replaceChildren();
  for (const line of lines || []) addTranscript(line);
  ol.scrollTop = ol.scrollHeight;
}

// a participant's line shows whether its input went (not delivered: struck through, red)
function markTranscript(id, status) {
  const li = document.getElementById("transcript").querySelector(`li[data-who="participant"][data-id="${CSS.escape(id)}"]`);
  if (li) li.dataset.status = status;
}

function setCountdown(state, leftS) {
  timeoutHeld = Boolean(state && state.timeout_held);
  countdownEnd = leftS === null || leftS === undefined ? null : nowS() + leftS;
  renderCountdown();
}

function renderCountdown() {
  const c = document.getElementById("countdown");
  const hold = document.getElementById("hold");
  let text, state;
  if (timeoutHeld) {
    text = "no-response timeout HELD";
    state = "held";
  } else if (countdownEnd === null) {
    text = "no-response timeout: not running";
    state = "off";
  } else {
    const left = Math.max(0, countdownEnd - nowS());
    text = left > 0 ? `no response in ${Math.ceil(left)} s` : "no response: timeout firing";
    state = left < 3 ? "soon" : "running";
    c.dataset.left = left.toFixed(1);
  }
  c.textContent = text;
  c.dataset.state = state;
  hold.setAttribute("aria-pressed", String(timeoutHeld));
  hold.classList.toggle("on", timeoutHeld);
  hold.firstChild.textContent = timeoutHeld ? "Release timeout " : "Hold timeout ";
}
