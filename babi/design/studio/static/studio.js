// The design studio page (thesis Fig. 48): 10 pairs, the enlarged face and 3D figure of the
// selected candidate, up/down editors, the case base and the non-IEC search (Fig. 46).
// Every operation is a POST to the studio's API, which answers with the new state; the
// event stream pushes the state whenever the automatic search (or another page) changes it.

import { faceSvg } from "./face.js";
import { bodyModel, draw } from "./wireframe.js";

const query = new URLSearchParams(location.search);
const token = query.get("token");
const base = location.pathname.endsWith("/") ? location.pathname : location.pathname.replace(/[^/]*$/, "");
const $ = (id) => document.getElementById(id);

let session = query.get("session") || "pleasure";
let state = null;
let selected = null; // {source: "parent"|"child"|"suggestion"|"case", pair, side, index, genes, score, estimate}
let editGenes = [5, 5, 5, 5, 5, 5, 0, 0, 0, 0];
let editScore = 5;
let scoreTouched = false;
let geneTouched = false;
let preview = null;
let previewKey = "";
let animStart = performance.now();
let pose = [30, 90];
const view = { yaw: 35, pitch: 20 };
let socket = null;
let socketRetry = 500;

function api(path) {
  const url = new URL(base + path, location.origin);
  if (token) url.searchParams.set("token", token);
  return url;
}

function showError(message) {
  const box = $("error");
  box.textContent = message;
  box.hidden = false;
}

function clearError() {
  $("error").hidden = true;
  $("error").textContent = "";
}

async function load() {
  try {
    const response = await fetch(api(`api/session/${encodeURIComponent(session)}`), { cache: "no-store" });
    const body = await response.json();
    if (!body.ok) return showError(body.error);
    render(body, true);
  } catch (err) {
    showError(`cannot reach the studio: ${err}`);
  }
}

async function op(name, args = {}) {
  try {
    const response = await fetch(api(`api/session/${encodeURIComponent(session)}/${name}`), {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify(args),
    });
    const body = await response.json();
    if (!body.ok) {
      showError(body.error);
      return null;
    }
    clearError();
    render(body, true);
    return body;
  } catch (err) {
    showError(`${name} failed: ${err}`);
    return null;
  }
}

function fmt(x) {
  return x === null || x === undefined ? "-" : Number(x).toFixed(1);
}

function tile(candidate, pick) {
  const div = document.createElement("div");
  if (!candidate) {
    div.className = "tile empty";
    div.textContent = "press Evolving";
    return div;
  }
  div.className = "tile";
  div.dataset.pair = candidate.pair;
  div.dataset.side = candidate.side;
  div.dataset.genes = candidate.genes.join(",");
  div.dataset.score = candidate.score ?? "";
  div.dataset.estimate = candidate.estimate ?? "";
  if (pick === candidate.side) div.classList.add("picked");
  if (selected && selected.source === candidate.side && selected.pair === candidate.pair) div.classList.add("selected");
  const box = document.createElement("input");
  box.type = "checkbox";
  box.className = "pick";
  box.dataset.pair = candidate.pair;
  box.dataset.side = candidate.side;
  box.checked = pick === candidate.side;
  box.title = `keep the ${candidate.side} of pair ${candidate.pair + 1}`;
  box.addEventListener("click", (event) => event.stopPropagation());
  box.addEventListener("change", () => op("pick", { pair: candidate.pair, side: box.checked ? candidate.side : null }));
  const info = document.createElement("div");
  info.className = "info";
  info.innerHTML =
    `<span class="genes">${candidate.genes.join(",")}</span><br>` +
    `score ${fmt(candidate.score)} · est ${fmt(candidate.estimate)}`;
  div.innerHTML = faceSvg(candidate.genes, { size: 56 });
  div.prepend(box);
  div.append(info);
  div.addEventListener("click", () => choose({ source: candidate.side, pair: candidate.pair, side: candidate.side, ...candidate }));
  return div;
}

function renderPairs(s) {
  const root = $("pairs");
  root.replaceChildren();
  for (const row of s.pairs) {
    const div = document.createElement("div");
    div.className = "pair";
    div.dataset.pair = row.pair;
    const index = document.createElement("span");
    index.className = "index";
    index.textContent = row.pair + 1;
    div.append(index, tile(row.parent, row.pick), tile(row.child, row.pick));
    root.append(div);
  }
}

function renderSuggestions(s) {
  const root = $("suggestions");
  root.replaceChildren();
  if (!s.suggestions.length) root.textContent = s.cases.length ? "none new yet" : "add a case: the search needs one";
  for (const sug of s.suggestions) {
    const div = document.createElement("div");
    div.className = "suggestion";
    div.dataset.genes = sug.genes.join(",");
    div.dataset.estimate = sug.estimate;
    if (selected && selected.source === "suggestion" && selected.genes.join(",") === div.dataset.genes) div.classList.add("selected");
    div.innerHTML = faceSvg(sug.genes, { size: 44 }) + `<span>est ${fmt(sug.estimate)} <span class="genes">${sug.genes.join(",")}</span></span>`;
    div.addEventListener("click", () => choose({ source: "suggestion", genes: sug.genes, score: null, estimate: sug.estimate }));
    root.append(div);
  }
}

function renderCases(s) {
  const root = $("cases");
  root.replaceChildren();
  if (!s.cases.length) root.textContent = "empty";
  for (const c of s.cases) {
    const div = document.createElement("div");
    div.className = "case";
    div.dataset.index = c.index;
    div.dataset.genes = c.genes.join(",");
    div.innerHTML = faceSvg(c.genes, { size: 44 }) + `<span class="case-score">${fmt(c.score)}</span>`;
    for (const [label, cls, delta] of [["▼", "rescore-down", -0.5], ["▲", "rescore-up", 0.5]]) {
      const b = document.createElement("button");
      b.type = "button";
      b.className = cls;
      b.textContent = label;
      b.title = "re-evaluate this case";
      b.addEventListener("click", (event) => {
        event.stopPropagation();
        op("rescore_case", { index: c.index, score: Math.min(10, Math.max(0, c.score + delta)) });
      });
      div.append(b);
    }
    const remove = document.createElement("button");
    remove.type = "button";
    remove.className = "remove";
    remove.textContent = "✕";
    remove.title = "remove this case";
    remove.addEventListener("click", (event) => {
      event.stopPropagation();
      op("remove_case", { index: c.index });
    });
    div.append(remove);
    div.addEventListener("click", () => choose({ source: "case", index: c.index, genes: c.genes, score: c.score, estimate: null }));
    root.append(div);
  }
}

function renderTabs(s) {
  const nav = $("emotions");
  const names = [...new Set([...s.emotions, ...s.sessions])];
  nav.replaceChildren(
    ...names.map((name) => {
      const b = document.createElement("button");
      b.type = "button";
      b.className = "emotion-tab" + (name === s.name ? " current" : "");
      b.dataset.name = name;
      b.textContent = name;
      b.addEventListener("click", () => switchSession(name));
      return b;
    }),
  );
}

function renderBody(s) {
  const b = s.body;
  const text = !b.available
    ? "no body"
    : `body ${b.open ? "open" : "not open"}${b.playing ? ", playing " + b.playing : ""}${b.error ? " (" + b.error + ")" : ""}`;
  $("body-status").textContent = text;
  $("body-status").dataset.open = String(b.open);
  $("body-status").dataset.playing = b.playing || "";
  $("play").disabled = !b.available || !b.open || Boolean(b.playing);
}

function render(s, authoritative) {
  if (state && state.name === s.name && s.revision < state.revision && !authoritative) return;
  state = s;
  document.body.dataset.revision = s.revision;
  document.body.dataset.session = s.name;
  document.body.dataset.generation = s.generation;
  document.body.dataset.search = s.search.state;
  document.body.dataset.searchGenerations = s.search.generations;
  $("status").textContent = `${s.name}: generation ${s.generation} · search ${s.search.state.replace("_", " ")} (${s.search.generations} generations) · ${s.cases.length} cases`;
  $("search-toggle").textContent = s.search.state === "off" ? "Start search" : "Stop search";
  $("search-toggle").dataset.on = String(s.search.state !== "off");
  renderTabs(s);
  refreshSelection(s);
  renderPairs(s);
  renderSuggestions(s);
  renderCases(s);
  renderBody(s);
  if (!$("save-name").value) $("save-name").placeholder = s.name;
  document.body.dataset.ready = "true";
}

function refreshSelection(s) {
  if (!selected) {
    choose({ source: "best", genes: s.best.genes, score: s.best.score, estimate: s.best.estimate }, false);
    return;
  }
  if (selected.source === "parent" || selected.source === "child") {
    const row = s.pairs[selected.pair];
    const c = row && (selected.source === "parent" ? row.parent : row.child);
    if (!c) {
      choose({ source: "parent", ...s.pairs[selected.pair].parent }, false);
      return;
    }
    const changed = c.genes.join(",") !== selected.genes.join(",");
    selected = { ...selected, ...c };
    if (changed || !geneTouched) setEditor(c.genes, c.score, c.estimate);
  }
}

function setEditor(genes, score, estimate) {
  editGenes = genes.slice();
  editScore = defaultScore(score, estimate);
  scoreTouched = false;
  geneTouched = false;
  renderEditors();
}

// What the score editor starts at: the candidate's score, else its estimate on the 0.5 grid.
function defaultScore(score, estimate) {
  if (score !== null && score !== undefined) return score;
  if (estimate === null || estimate === undefined) return 5;
  return Math.floor(estimate / 0.5 + 0.5) * 0.5;
}

function choose(candidate, redraw = true) {
  selected = candidate;
  setEditor(candidate.genes, candidate.score, candidate.estimate);
  if (redraw && state) render(state, true);
}

function renderEditors() {
  const root = $("gene-editors");
  if (!root.children.length && state) {
    state.genes.forEach((g, k) => {
      const ed = document.createElement("span");
      ed.className = "editor gene-editor";
      ed.dataset.gene = k;
      ed.title = `p${k + 1} ${g.key}: ${g.meaning}`;
      ed.innerHTML =
        `<span class="label">p${k + 1}</span><button type="button" class="down" aria-label="p${k + 1} down">▼</button>` +
        `<output id="gene-p${k + 1}"></output><button type="button" class="up" aria-label="p${k + 1} up">▲</button>`;
      ed.querySelector(".down").addEventListener("click", () => bump(k, -1));
      ed.querySelector(".up").addEventListener("click", () => bump(k, 1));
      root.append(ed);
    });
  }
  editGenes.forEach((v, k) => {
    const out = $(`gene-p${k + 1}`);
    if (out) out.textContent = v;
  });
  $("score-value").textContent = editScore.toFixed(1);
  $("selected-genes").textContent = `${selected ? selected.source : ""} ${editGenes.join(",")}`;
  $("selected-genes").dataset.genes = editGenes.join(",");
  $("enlarged").innerHTML = faceSvg(editGenes, { size: 240 });
  fetchPreview();
}

function bump(k, delta) {
  editGenes[k] = Math.min(10, Math.max(0, editGenes[k] + delta));
  geneTouched = true;
  renderEditors();
}

function bumpScore(delta) {
  editScore = Math.min(10, Math.max(0, editScore + delta));
  scoreTouched = true;
  $("score-value").textContent = editScore.toFixed(1);
}

async function fetchPreview() {
  const key = editGenes.join(",");
  if (key === previewKey) return;
  previewKey = key;
  try {
    const response = await fetch(api(`api/preview?genes=${key}`));
    const body = await response.json();
    if (body.ok && previewKey === key) {
      preview = body;
      animStart = performance.now();
    }
  } catch (err) {
    showError(`preview failed: ${err}`);
  }
}

function frameAt(now) {
  if (!preview) return pose;
  if (!$("animate").checked) return preview.pose;
  const frames = preview.frames;
  const cycle = preview.duration_ms + 800;
  const t = (now - animStart) % cycle;
  let i = 0;
  while (i + 1 < frames.length && frames[i + 1][0] <= t) i++;
  return [frames[i][1], frames[i][2]];
}

function tick(now) {
  pose = frameAt(now);
  draw($("figure"), bodyModel(pose[0], pose[1], editGenes), view);
  requestAnimationFrame(tick);
}

function slotArgs() {
  return { pair: selected.pair, side: selected.source };
}

function isSlot() {
  return selected && (selected.source === "parent" || selected.source === "child");
}

async function addCase() {
  if (!selected) return showError("select a candidate first");
  if (isSlot() && !geneTouched) return op("add_case", { ...slotArgs(), score: editScore });
  return op("add_case", { genes: editGenes, score: editScore });
}

async function applyEdit() {
  if (!isSlot()) return showError("select a parent or a child to edit it");
  if (geneTouched) return op("edit", { ...slotArgs(), genes: editGenes, score: scoreTouched ? editScore : null });
  if (scoreTouched) return op("score", { ...slotArgs(), score: editScore });
  return showError("nothing to apply: change a gene or the score first");
}

function connect() {
  if (socket) socket.close();
  const url = api(`api/session/${encodeURIComponent(session)}/events`);
  url.protocol = location.protocol === "https:" ? "wss:" : "ws:";
  const ws = new WebSocket(url);
  socket = ws;
  ws.addEventListener("open", () => (socketRetry = 500));
  ws.addEventListener("message", (event) => {
    const data = JSON.parse(event.data);
    if (data.type === "state" && data.name === session) render(data, false);
  });
  ws.addEventListener("close", () => {
    if (socket !== ws) return;
    setTimeout(connect, socketRetry);
    socketRetry = Math.min(5000, socketRetry * 2);
  });
}

function switchSession(name) {
  if (name === session) return;
  session = name;
  selected = null;
  state = null;
  const url = new URL(location.href);
  url.searchParams.set("session", name);
  history.replaceState(null, "", url);
  load().then(connect);
}

function dragToRotate(canvas) {
  let last = null;
  canvas.addEventListener("pointerdown", (event) => {
    last = [event.clientX, event.clientY];
    canvas.setPointerCapture(event.pointerId);
  });
  canvas.addEventListener("pointermove", (event) => {
    if (!last) return;
    view.yaw += (event.clientX - last[0]) * 0.5;
    view.pitch = Math.max(-89, Math.min(89, view.pitch + (event.clientY - last[1]) * 0.5));
    last = [event.clientX, event.clientY];
    canvas.dataset.yaw = view.yaw.toFixed(1);
    canvas.dataset.pitch = view.pitch.toFixed(1);
  });
  const end = () => (last = null);
  canvas.addEventListener("pointerup", end);
  canvas.addEventListener("pointercancel", end);
}

$("evolve").addEventListener("click", () => op("evolve"));
$("select").addEventListener("click", () => op("select"));
$("reset").addEventListener("click", () => op("reset"));
$("add-case").addEventListener("click", addCase);
$("apply-edit").addEventListener("click", applyEdit);
$("score-up").addEventListener("click", () => bumpScore(0.5));
$("score-down").addEventListener("click", () => bumpScore(-0.5));
$("search-toggle").addEventListener("click", () => op("search", { on: !state || state.search.state === "off" }));
$("fast-forward").addEventListener("click", () => op("fast_forward", { generations: 10 }));
$("play").addEventListener("click", () => op("play", { genes: editGenes }));
$("open-body").addEventListener("click", () => op("play", { motion: "open" }));
$("close-body").addEventListener("click", () => op("play", { motion: "close" }));
$("save").addEventListener("click", () => op("save", { genes: editGenes, name: $("save-name").value.trim() || session }));
dragToRotate($("figure"));

// For tests and for the curious: the models the page draws with.
window.studio = { bodyModel, faceSvg, view, pose: () => pose, state: () => state, editGenes: () => editGenes.slice() };

load().then(connect);
requestAnimationFrame(tick);
