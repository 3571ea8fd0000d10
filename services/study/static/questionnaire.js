"use strict";
// The participant's questionnaire: SBQ items per scenario (1-5) and openness per stage (1-3).
// Scenario titles come from the server (the scenario registry), never from this file.
let titles = {};
const titleOf = (sc) => (titles[sc] ? `the ${titles[sc]}` : sc);

function el(tag, attrs = {}, text = "") {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text) e.textContent = text;
  return e;
}

function scaleTable(rows, scale, namePrefix) {
  const table = el("table");
  const head = el("tr");
  head.appendChild(el("th"));
  for (const [pt, label] of Object.entries(scale)) head.appendChild(el("th", { class: "point" }, `${pt} ${label}`));
  table.appendChild(head);
  for (const row of rows) {
    const tr = el("tr");
    tr.appendChild(el("td", {}, row.text));
    for (const pt of Object.keys(scale)) {
      const td = el("td", { class: "choice" });
      const input = el("input", { type: "radio", name: `${namePrefix}:${row.key}`, value: pt,
                                  "aria-label": `${row.text}: ${scale[pt]}` });
      td.appendChild(input);
      tr.appendChild(td);
    }
    table.appendChild(tr);
  }
  return table;
}

function collect(prefix) {
  const out = {};
  document.querySelectorAll(`input[type=radio]:checked`).forEach((r) => {
    const [p, group, key] = r.name.split(":");
    if (p !== prefix) return;
    (out[group] = out[group] || {})[key] = Number(r.value);
  });
  return out;
}

window.addEventListener("DOMContentLoaded", async () => {
  const form = await (await fetch("/api/form")).json();
  titles = form.titles || {};
  document.getElementById("who").textContent = `participant ${form.participant_id}`;
  const sbq = document.getElementById("sbq");
  for (const sc of form.scenarios) {
    sbq.appendChild(el("h2", {}, `After ${titleOf(sc)}: how much do you agree?`));
    sbq.appendChild(scaleTable(form.items.map((i) => ({ key: i.id, text: i.text })), form.likert, `sbq:${sc}`));
  }
  const rep = document.getElementById("report");
  rep.appendChild(el("h2", {}, form.self_report.question));
  rep.appendChild(scaleTable(form.self_report.stages.map((s) => ({
    key: `${s.scenario}/${s.stage}`, text: `${titleOf(s.scenario)}: ${s.stage.replace("_", " ")}`,
  })), form.self_report.scale, "report:all"));
  document.getElementById("submit").addEventListener("click", async () => {
    const body = { sbq: collect("sbq"), self_report: collect("report").all || {} };
    const r = await fetch("/api/answers", { method: "POST", headers: { "Content-Type": "application/json" },
                                            body: JSON.stringify(body) });
    const status = document.getElementById("status");
    if (!r.ok) { status.textContent = `not saved: ${await r.text()}`; return; }
    const res = await r.json();
    status.textContent = `saved: ${res.sbq} answers and ${res.self_report} stage ratings`;
  });
});
