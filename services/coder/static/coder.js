"use strict";
// The coder page: one pose at a time, four components from the keyboard, saved on Enter.
const KEYS = {
  q: ["lower_trunk", "A"], w: ["lower_trunk", "N"], e: ["lower_trunk", "T"],
  a: ["upper_trunk", "A"], s: ["upper_trunk", "N"], d: ["upper_trunk", "T"],
  z: ["arms", "A"], x: ["arms", "N"], c: ["arms", "T"],
  "1": ["lean", "upright"], "2": ["lean", "forward"], "3": ["lean", "back"],
  "4": ["lean", "left"], "5": ["lean", "right"],
};
const FIELDS = ["lower_trunk", "upper_trunk", "lean", "arms"];
let poses = [];
let current = 0;
let choice = {};
let kind = "color";

function $(id) { return document.getElementById(id); }

function render() {
  const list = $("list");
  list.textContent = "";
  poses.forEach((p, i) => {
    const li = document.createElement("li");
    li.textContent = `${p.session} pose ${p.pose_id} (frames ${p.start_frame}-${p.end_frame ?? "…"})`;
    li.dataset.i = String(i);
    if (p.coded) li.classList.add("done");
    if (i === current) li.classList.add("current");
    li.addEventListener("click", () => show(i));
    list.appendChild(li);
  });
  const done = poses.filter((p) => p.coded).length;
  $("progress").textContent = `${done} of ${poses.length} coded`;
  const p = poses[current];
  if (!p) { $("title").textContent = "no poses to code"; return; }
  $("title").textContent = `${p.session}, pose ${p.pose_id}, frame ${p.shown_frame}` +
    (p.participant_id ? `, participant ${p.participant_id}` : "");
  document.querySelectorAll("#form tr").forEach((tr) => {
    tr.querySelectorAll("button").forEach((b) => {
      b.classList.toggle("on", choice[tr.dataset.field] === b.dataset.v);
    });
  });
  $("save").classList.toggle("on", FIELDS.every((f) => choice[f]));
  $("result").textContent = p.coded ? `saved: level ${p.coded.level}, finer ${p.coded.finer}` : "";
}

function show(i) {
  if (i < 0 || i >= poses.length) return;
  current = i;
  const c = poses[i].coded;
  choice = c ? Object.fromEntries(FIELDS.map((f) => [f, c[f]])) : {};
  $("frame").src = `/api/image/${i}?kind=${kind}`;
  $("view").textContent = kind === "color" ? "colour (V: depth)" : "depth (V: colour)";
  render();
}

async function save() {
  if (!FIELDS.every((f) => choice[f])) {
    $("result").textContent = "choose all four first";
    return;
  }
  const r = await fetch(`/api/code/${current}`, {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(choice),
  });
  if (!r.ok) { $("result").textContent = `not saved: ${await r.text()}`; return; }
  poses[current] = await r.json();
  const next = poses.findIndex((p, i) => i > current && !p.coded);
  if (next >= 0) show(next); else render();
}

document.addEventListener("keydown", (ev) => {
  if (ev.ctrlKey || ev.metaKey || ev.altKey) return;
  const k = ev.key.toLowerCase();
  if (KEYS[k]) { const [f, v] = KEYS[k]; choice[f] = v; render(); ev.preventDefault(); }
  else if (k === "enter") { save(); ev.preventDefault(); }
  else if (k === "arrowright" || k === "j") show(current + 1);
  else if (k === "arrowleft" || k === "k") show(current - 1);
  else if (k === "v") { kind = kind === "color" ? "depth" : "color"; show(current); }
});

window.addEventListener("DOMContentLoaded", async () => {
  document.querySelectorAll("#form tr").forEach((tr) => {
    tr.querySelectorAll("button").forEach((b) => b.addEventListener("click", () => {
      choice[tr.dataset.field] = b.dataset.v; render();
    }));
  });
  $("save").addEventListener("click", save);
  const r = await fetch("/api/poses");
  const data = await r.json();
  $("who").textContent = `coder ${data.coder}`;
  poses = data.poses;
  const first = poses.findIndex((p) => !p.coded);
  show(first >= 0 ? first : 0);
});
