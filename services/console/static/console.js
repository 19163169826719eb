// tosmnav console: the map, the robots live, tasks, SPARQL. Plain JavaScript, no build step.
"use strict";
const $ = (sel) => document.querySelector(sel);
const SVGNS = "http://www.w3.org/2000/svg";
const state = { views: [], view: null, placeView: {}, centroids: {}, robots: {}, timer: null, revision: -1 };

function token() { return localStorage.getItem("tosmnav-token") || ""; }
$("#token").value = token();
$("#token").addEventListener("change", (e) => { localStorage.setItem("tosmnav-token", e.target.value.trim()); start(); });

async function api(path, opts = {}) {
  const headers = Object.assign({ "Accept": "application/json" }, opts.headers || {});
  if (token()) headers["Authorization"] = "Bearer " + token();
  if (opts.json !== undefined) { headers["Content-Type"] = "application/json"; opts.body = JSON.stringify(opts.json); }
  const r = await fetch(path, { method: opts.method || "GET", headers, body: opts.body });
  let body = null;
  try { body = await r.json(); } catch (e) { body = { code: "internal", message: "not JSON: " + r.status }; }
  if (!r.ok && !(opts.accept || []).includes(r.status)) throw Object.assign(new Error(body.message || r.statusText), { body, status: r.status });
  return body;
}

function el(tag, attrs = {}, text) {
  const e = tag.startsWith("svg:") ? document.createElementNS(SVGNS, tag.slice(4)) : document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) if (v !== undefined && v !== null) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

// ------------------------------------------------------------------ the map
async function loadMap() {
  const m = await api("/api/map");
  state.revision = m.revision;
  state.views = m.views;
  state.placeView = {}; state.centroids = {};
  for (const v of m.views) for (const p of v.places) {
    if (!(p.name in state.placeView)) state.placeView[p.name] = v.name;
    if (p.centroid) state.centroids[p.name] = p.centroid;
  }
  const nav = $("#views"); nav.replaceChildren();
  for (const v of m.views) {
    const b = el("button", { type: "button", "data-view": v.name }, v.title);
    b.addEventListener("click", () => { state.view = v.name; drawMap(); });
    nav.append(b);
  }
  if (!state.view || !m.views.some((v) => v.name === state.view)) state.view = m.views.length ? m.views[0].name : null;
  drawMap();
}

function currentView() { return state.views.find((v) => v.name === state.view); }

function drawMap() {
  const v = currentView(); const svg = $("#map"); svg.replaceChildren();
  for (const b of document.querySelectorAll("#views button")) b.classList.toggle("on", b.dataset.view === state.view);
  if (!v) return;
  const [x0, y0, x1, y1] = v.bounds; const pad = 2;
  const W = x1 - x0 + 2 * pad, H = y1 - y0 + 2 * pad;
  state.tf = (x, y) => [x - x0 + pad, y1 - y + pad];
  state.unit = Math.max(W, H) / 100;
  svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
  const pts = (b) => b.map(([x, y]) => state.tf(x, y).join(",")).join(" ");
  const g = el("svg:g", { id: "places" }); svg.append(g);
  for (const p of v.outlines) if (p.boundary.length) g.append(el("svg:polygon", { points: pts(p.boundary), fill: "none", stroke: "#555", "stroke-width": state.unit * 0.25 }));
  for (const p of v.places) {
    if (!p.boundary.length) continue;
    const poly = el("svg:polygon", { points: pts(p.boundary), fill: p.blocked ? "#f3b0b0" : p.colour,
      stroke: p.blocked ? "#d00" : (p.elevator ? "#333" : "#999"), "stroke-width": state.unit * (p.blocked || p.elevator ? 0.5 : 0.1),
      "data-place": p.name, class: "place" + (p.blocked ? " blocked" : "") + (p.elevator ? " elevator" : "") });
    poly.append(el("svg:title", {}, `${p.name} (${p.classes.join(", ")})${p.blocked ? " — blocked" : ""}`));
    g.append(poly);
    if (p.centroid && (p.leaf && !p.doorway)) {
      const [cx, cy] = state.tf(...p.centroid);
      g.append(el("svg:text", { x: cx, y: cy, "text-anchor": "middle", "font-size": state.unit * 0.9, fill: "#333" }, p.name));
    }
  }
  const go = el("svg:g", { id: "objects" }); svg.append(go);
  for (const o of v.objects) {
    const [cx, cy] = state.tf(o.x, o.y);
    let shape;
    if (o.door) {
      shape = el("svg:circle", { cx, cy, r: state.unit * 0.6, fill: o.state === "closed" ? "#d22" : (o.state === "open" ? "#2a2" : "#e90"),
        stroke: o.material === "glass" ? "#09c" : "#222", "stroke-width": state.unit * 0.2, class: "door " + (o.state || "") });
    } else {
      const s = state.unit * (o.stuff ? 0.9 : 0.5);
      shape = el("svg:rect", { x: cx - s / 2, y: cy - s / 2, width: s, height: s, fill: o.stuff ? "#7b3fa0" : "#777", class: o.stuff ? "stuff" : "object" });
    }
    shape.setAttribute("data-object", o.name);
    shape.append(el("svg:title", {}, `${o.name} (${o.classes.join(", ")})${o.state ? " " + o.state : ""}${o.material ? ", " + o.material : ""}`));
    go.append(shape);
  }
  svg.append(el("svg:g", { id: "plans" })); svg.append(el("svg:g", { id: "robot-marks" }));
  drawRobots();
}

function viewOfRobot(r) {
  const s = r.state; const place = s ? s.place : r.located_at;
  return state.placeView[place];
}

function drawRobots() {
  const v = currentView(); if (!v || !state.tf) return;
  const g = $("#robot-marks"), gp = $("#plans"); if (!g || !gp) return;
  g.replaceChildren(); gp.replaceChildren();
  for (const r of Object.values(state.robots)) {
    if (r.plan && r.plan.places) {
      const pts = r.plan.places.filter((p) => state.placeView[p] === v.name && state.centroids[p]).map((p) => state.tf(...state.centroids[p]).join(","));
      if (pts.length > 1) gp.append(el("svg:polyline", { points: pts.join(" "), fill: "none", stroke: "#1565c0", "stroke-width": state.unit * 0.4,
        "stroke-dasharray": `${state.unit} ${state.unit * 0.6}`, "data-plan": r.name }));
    }
    if (viewOfRobot(r) !== v.name) continue;
    let x, y, yaw = 0;
    if (r.state) { x = r.state.x; y = r.state.y; yaw = r.state.yaw; }
    else if (state.centroids[r.located_at]) { [x, y] = state.centroids[r.located_at]; }
    else continue;
    const [px, py] = state.tf(x, y); const s = state.unit * 1.6;
    const deg = -yaw * 180 / Math.PI;
    const mark = el("svg:g", { transform: `translate(${px},${py}) rotate(${deg})`, class: "robot", "data-robot": r.name });
    mark.append(el("svg:polygon", { points: `${s},0 ${-s * 0.7},${s * 0.6} ${-s * 0.7},${-s * 0.6}`, fill: "#ff8f00", stroke: "#000", "stroke-width": state.unit * 0.15 }));
    mark.append(el("svg:title", {}, r.name));
    g.append(mark);
    g.append(el("svg:text", { x: px + s, y: py - s, "font-size": state.unit * 1.3, fill: "#b35c00", "font-weight": "bold" }, r.name));
  }
}

// ------------------------------------------------------------------ robots
async function loadRobots() {
  const rs = await api("/api/robots");
  const f = $("#f-robot"); const chosen = f.value;
  f.replaceChildren(el("option", { value: "" }, "any robot (the dispatcher chooses)"));
  state.robots = {};
  for (const r of rs.robots) { state.robots[r.name] = r; f.append(el("option", { value: r.name }, `${r.name} (${r.kind.join(", ")})`)); }
  f.value = chosen in state.robots ? chosen : "";
  renderRobots(); drawRobots();
}

function renderRobots() {
  const tb = $("#robots tbody"); tb.replaceChildren();
  for (const r of Object.values(state.robots)) {
    const s = r.state;
    const tr = el("tr", { "data-robot": r.name });
    tr.append(el("td", {}, r.name), el("td", {}, r.kind.join(", ")), el("td", { class: "place" }, s ? s.place : (r.located_at || "?")),
      el("td", {}, s ? `${Math.round(s.yaw * 180 / Math.PI)}°` : "?"),
      el("td", { class: "behavior" }, r.behavior ? r.behavior.behavior.slice(0, 1).concat(r.behavior.behavior.slice(2)).join(" ") : "idle"),
      el("td", {}, r.queue === null || r.queue === undefined ? "—" : (r.queue.map((q) => q.task_id).join(", ") || "empty")));
    tb.append(tr);
  }
}

// ------------------------------------------------------------------ the task form
function showFields() {
  const kind = $("#f-task").value;
  for (const l of document.querySelectorAll("#task-form .f")) l.style.display = l.classList.contains(kind) ? "block" : "none";
}

async function loadOptions() {
  const robot = $("#f-robot").value;
  const o = await api("/api/places" + (robot ? "?robot=" + encodeURIComponent(robot) : ""));
  const fill = (sel, items, first) => {
    const e = $(sel); const old = Array.from(e.selectedOptions || []).map((x) => x.value); e.replaceChildren();
    if (first !== undefined) e.append(el("option", { value: "" }, first));
    for (const it of items) e.append(el("option", { value: it }, it));
    for (const opt of e.options) if (old.includes(opt.value)) opt.selected = true;
  };
  fill("#f-goal", o.goals); fill("#f-stuff", o.stuff); fill("#f-pickup", o.pickups, "where the map has it");
  fill("#f-places", o.places); fill("#f-region", o.regions);
}

function formTask() {
  const kind = $("#f-task").value;
  const t = { task: kind, robot: $("#f-robot").value, return_home: $("#f-home").checked };
  if (kind === "guidance" || kind === "delivery") t.goal = $("#f-goal").value;
  if (kind === "delivery") { t.stuff = $("#f-stuff").value; if ($("#f-pickup").value) t.pickup = $("#f-pickup").value; }
  if (kind === "surveillance") t.places = Array.from($("#f-places").selectedOptions).map((o) => o.value);
  if (kind === "patrol") t.region = $("#f-region").value;
  return t;
}

function showResult(html, cls) { const d = $("#form-result"); d.className = cls; d.replaceChildren(...html); }

async function submitTask(ev) {
  ev.preventDefault();
  try {
    const rep = await api("/api/tasks", { method: "POST", json: formTask() });
    if (rep.status === "refused") {
      const items = [el("div", { id: "refusal" }, `refused: ${rep.reason}`)];
      const ul = el("ul");
      for (const c of rep.candidates) if (!c.feasible) ul.append(el("li", {}, `${c.robot}: ${c.obstacle || "other"}${c.subject ? " " + c.subject : ""} — ${c.reason}`));
      items.push(ul); showResult(items, "refused");
    } else {
      showResult([el("div", { id: "accepted" }, `${rep.task_id}: ${rep.status}${rep.robot ? " to " + rep.robot : ""} — ${rep.reason}`)], "ok");
    }
    scheduleTasks();
  } catch (e) { showResult([el("div", { id: "refusal" }, `${e.body ? e.body.code : "error"}: ${e.message}`)], "error"); }
}

async function dryRun() {
  const t = formTask();
  if (!t.robot) { showResult([el("div", {}, "a dry-run plan is for one robot: choose one")], "error"); return; }
  delete t.return_home;
  try {
    const rep = await api("/api/plan", { method: "POST", json: t });
    const ok = rep.status.startsWith("solved");
    showResult([el("div", { id: ok ? "accepted" : "refusal" }, `${rep.status}: ${rep.behaviors.length} behaviors, ${rep.duration.toFixed(1)} s${rep.reason ? " — " + rep.reason : ""}`)], ok ? "ok" : "refused");
  } catch (e) { showResult([el("div", { id: "refusal" }, `${e.body ? e.body.code : "error"}: ${e.message}`)], "error"); }
}

// ------------------------------------------------------------------ tasks
function scheduleTasks() { clearTimeout(state.timer); state.timer = setTimeout(() => loadTasks().catch(noteError), 150); }

async function loadTasks() {
  const tl = await api("/api/tasks");
  const tb = $("#tasks tbody"); tb.replaceChildren();
  for (const t of tl.tasks.slice().reverse()) {
    const r = t.request; const what = r.goal || (r.places || []).join(",") || r.region || "";
    const why = [t.reason].concat(t.replans.map((p) => `re-plan ${p.round}: ${p.reason || p.kind}`)).filter(Boolean).join("; ");
    const tr = el("tr", { "data-task": t.task_id });
    tr.append(el("td", {}, t.task_id), el("td", {}, r.task), el("td", {}, what), el("td", {}, t.robot || "—"),
      el("td", { class: "state state-" + t.state }, t.state), el("td", {}, (t.progress ? `behavior ${t.progress.behavior} of ${t.progress.of}; ` : "") + why));
    const td = el("td");
    if (!["succeeded", "failed", "cancelled"].includes(t.state)) {
      const b = el("button", { type: "button", class: "cancel" }, "cancel");
      b.addEventListener("click", () => api(`/api/tasks/${encodeURIComponent(t.task_id)}/cancel`, { method: "POST", accept: [409] }).then(scheduleTasks).catch(noteError));
      td.append(b);
    }
    tr.append(td); tb.append(tr);
  }
}

// ------------------------------------------------------------------ SPARQL
async function runSparql(ev) {
  ev.preventDefault();
  $("#sparql-error").textContent = "";
  const head = $("#sparql-results thead"), body = $("#sparql-results tbody"); head.replaceChildren(); body.replaceChildren();
  try {
    const res = await api("/sparql?query=" + encodeURIComponent($("#sparql-text").value), { headers: { "Accept": "application/sparql-results+json" } });
    if ("boolean" in res) { body.append(el("tr", {}, "")); body.firstChild.append(el("td", {}, String(res.boolean))); return; }
    const vars = res.head.vars; const hr = el("tr"); for (const v of vars) hr.append(el("th", {}, v)); head.append(hr);
    for (const b of res.results.bindings) {
      const tr = el("tr"); for (const v of vars) tr.append(el("td", {}, b[v] ? b[v].value.replace(/^.*#/, "") : "")); body.append(tr);
    }
  } catch (e) { $("#sparql-error").textContent = `${e.body ? e.body.code : "error"}: ${e.message}`; }
}

// ------------------------------------------------------------------ live events (Server-Sent Events over fetch, so the token goes in a header)
let stream = null;
async function listen() {
  if (stream) stream.abort();
  stream = new AbortController();
  const headers = token() ? { "Authorization": "Bearer " + token() } : {};
  const r = await fetch("/api/events", { headers, signal: stream.signal });
  if (!r.ok) throw new Error("events: " + r.status);
  $("#status").textContent = "live";
  const reader = r.body.getReader(); const dec = new TextDecoder(); let buf = "";
  for (;;) {
    const { value, done } = await reader.read();
    if (done) break;
    buf += dec.decode(value, { stream: true });
    let i;
    while ((i = buf.indexOf("\n\n")) >= 0) {
      const chunk = buf.slice(0, i); buf = buf.slice(i + 2);
      let type = "message", data = "";
      for (const line of chunk.split("\n")) {
        if (line.startsWith("event: ")) type = line.slice(7); else if (line.startsWith("data: ")) data += line.slice(6);
      }
      if (data) onEvent(type, JSON.parse(data));
    }
  }
  $("#status").textContent = "disconnected";
}

let redraw = false;
function soon() { if (!redraw) { redraw = true; requestAnimationFrame(() => { redraw = false; renderRobots(); drawRobots(); }); } }

function onEvent(type, d) {
  if (type === "robot_state") { const r = state.robots[d.robot]; if (r) { r.state = d; soon(); } }
  else if (type === "plan") { const r = state.robots[d.robot]; if (r) { r.plan = d.plan; soon(); } }
  else if (type === "task_event") {
    const r = state.robots[d.robot];
    if (r && d.kind === "behavior_started") r.behavior = { task_id: d.task_id, index: d.behavior_index, behavior: d.behavior };
    if (r && d.final) r.behavior = null;
    soon();
    if (["replanning", "failure", "behavior_started"].includes(d.kind)) scheduleTasks();
  } else if (type === "fleet_event") { scheduleTasks(); loadRobots().catch(noteError); }
  else if (type === "map_changed") {
    if ((d.changes || []).some((c) => c.kind !== "robot_located")) loadMap().catch(noteError);
  }
}

function noteError(e) { $("#status").textContent = (e.body ? e.body.code + ": " : "") + e.message; }

async function start() {
  try {
    await loadMap(); await loadRobots(); await loadOptions(); await loadTasks().catch(() => {});
    listen().catch(noteError);
  } catch (e) { noteError(e); }
}

$("#f-task").addEventListener("change", showFields);
$("#f-robot").addEventListener("change", () => loadOptions().catch(noteError));
$("#task-form").addEventListener("submit", submitTask);
$("#f-plan").addEventListener("click", dryRun);
$("#sparql-form").addEventListener("submit", runSparql);
showFields();
start();
