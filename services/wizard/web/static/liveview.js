// The live view of the wizard console: the camera preview (binary frames 0x01 + JPEG), the
// robot's microphone (0x02 + rate, channels, pcm_s16le, played with WebAudio) and the level
// timeline. Loaded before app.js, which owns the connection and calls these functions.
"use strict";

let audioCtx = null;
let audioNext = 0;
let listening = false;
let previewUrl = null;

function onBinary(buf) {
  const bytes = new Uint8Array(buf);
  if (bytes[0] === 1) {
    const blob = new Blob([bytes.subarray(1)], { type: "image/jpeg" });
    const url = URL.createObjectURL(blob);
    $("preview").src = url;
    if (previewUrl) URL.revokeObjectURL(previewUrl);
    previewUrl = url;
  } else if (bytes[0] === 2 && audioCtx) {
    const dv = new DataView(buf);
    const rate = dv.getUint32(1, true);
    const channels = dv.getUint8(5);
    const pcm = new Int16Array(buf.slice(6, 6 + Math.floor((buf.byteLength - 6) / 2) * 2));
    const frames = Math.floor(pcm.length / channels);
    if (frames === 0) return;
    const ab = audioCtx.createBuffer(channels, frames, rate);
    for (let ch = 0; ch < channels; ch++) {
      const data = ab.getChannelData(ch);
      for (let i = 0; i < frames; i++) data[i] = pcm[i * channels + ch] / 32768;
    }
    const src = audioCtx.createBufferSource();
    src.buffer = ab;
    src.connect(audioCtx.destination);
    const now = audioCtx.currentTime;
    if (audioNext < now || audioNext > now + 2) audioNext = now + 0.05;  // resync, bounded lag
    src.start(audioNext);
    audioNext += ab.duration;
  }
}

function toggleListen() {
  listening = !listening;
  if (listening && !audioCtx) {
    const Ctx = window.AudioContext || window.webkitAudioContext;
    if (Ctx) audioCtx = new Ctx();
  }
  if (audioCtx && listening) audioCtx.resume();
  $("listen").setAttribute("aria-pressed", String(listening));
  $("listen").classList.toggle("on", listening);
  sendRaw({ type: "listen", on: listening });
}

function drawTimeline() {
  const cv = $("timeline");
  const g = cv.getContext("2d");
  const W = cv.width, H = cv.height, left = 30, top = 6, bottom = H - 14;
  g.clearRect(0, 0, W, H);
  g.font = "11px sans-serif";
  g.fillStyle = "#9aa4b2";
  for (const [name, y] of Object.entries(LEVEL_Y)) {
    const py = bottom - ((y - 1) / 3) * (bottom - top);
    g.fillText(name, 4, py + 4);
    g.strokeStyle = "#2b3240";
    g.beginPath(); g.moveTo(left, py); g.lineTo(W, py); g.stroke();
  }
  if (!timeline.length) { g.fillText("no level yet", left + 8, H / 2); return; }
  const t1 = Math.max(timeline[timeline.length - 1].time_s, Date.now() / 1000);
  const t0 = Math.min(timeline[0].time_s, t1 - 60);
  const span = Math.max(1, t1 - t0);
  const x = (t) => left + ((t - t0) / span) * (W - left - 4);
  const y = (p) => bottom - ((p.finer - 1) / 11) * (bottom - top);
  g.strokeStyle = "#f0b429";
  g.lineWidth = 2;
  g.beginPath();
  timeline.forEach((p, i) => {
    if (i === 0) g.moveTo(x(p.time_s), y(p));
    else { g.lineTo(x(p.time_s), y(timeline[i - 1])); g.lineTo(x(p.time_s), y(p)); }
  });
  g.lineTo(x(t1), y(timeline[timeline.length - 1]));
  g.stroke();
  g.lineWidth = 1;
  g.strokeStyle = "#7fb3ff";
  for (const m of markers) {
    if (m.time_s < t0) continue;
    g.beginPath(); g.moveTo(x(m.time_s), top); g.lineTo(x(m.time_s), bottom); g.stroke();
  }
  g.fillStyle = "#9aa4b2";
  g.fillText(`${Math.round(span / 60)} min`, W - 40, H - 2);
}

