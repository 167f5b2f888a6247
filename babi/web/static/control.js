// The control page: say something, press a command or a motion, stop everything, and
// watch BaBi's status, conversation and body. Requests go to the daemon's own handlers
// (POST /api/say, /api/stop, /api/motion; GET /api/status), the rest comes from /events.

import { BodyView } from "/static/body_view.js";
import { babi, connect, mark } from "/static/stream.js";

const $ = (id) => document.getElementById(id);
const bodyView = new BodyView($("top-view"), $("side-view"), $("body-readout"));
const rows = new Map();
let statusTimer = null;

async function post(path, payload) {
  const response = await fetch(path, {
    method: "POST",
    headers: { "Content-Type": "application/json" },
    body: JSON.stringify(payload || {}),
  });
  const reply = await response.json();
  return reply;
}

function showAnswer(reply) {
  const answer = $("answer");
  if (reply.ok) {
    answer.textContent = reply.reply || (reply.stopped ? "stopped" : reply.motion ? `playing ${reply.motion}` : "ok");
    answer.dataset.ok = "true";
  } else {
    answer.textContent = `error: ${reply.error}`;
    answer.dataset.ok = "false";
  }
}

async function say(text) {
  try {
    showAnswer(await post("/api/say", { text }));
  } catch (err) {
    showAnswer({ ok: false, error: String(err) });
  }
}

$("say-form").addEventListener("submit", (event) => {
  event.preventDefault();
  const input = $("say-text");
  const text = input.value.trim();
  if (!text) return;
  input.value = "";
  say(text);
});

$("stop").addEventListener("click", async () => {
  try {
    showAnswer(await post("/api/stop"));
  } catch (err) {
    showAnswer({ ok: false, error: String(err) });
  }
});

function buttons(container, items, onClick) {
  container.replaceChildren(
    ...items.map((item) => {
      const button = document.createElement("button");
      button.type = "button";
      button.textContent = item.label;
      button.dataset.name = item.name;
      button.title = item.title || "";
      button.addEventListener("click", () => onClick(item));
      return button;
    }),
  );
}

function renderStatus(reply) {
  const list = $("status");
  if (!reply.ok) {
    list.replaceChildren(...term("error", reply.error));
    return;
  }
  const body = reply.body || {};
  const link = body.link || {};
  const web = reply.web || {};
  const entries = [
    ["babi", `${reply.version} (pid ${reply.pid}, up ${Math.round(reply.uptime_s)} s)`],
    ["body", `${link.transport} ${link.state}${link.detail ? ` - ${link.detail}` : ""}`],
    ["motion", `${body.motion || "idle"} (last code ${body.last_code || "-"}, ${body.queued} queued)`],
    ["speech", `${reply.speech.engine}${reply.speech.speaking ? " (speaking)" : ""}`],
    ["chat", reply.chat.backend],
    ["face", reply.face ? `${reply.face.emotion}${reply.face.speaking ? " (talking)" : ""}` : "off"],
    ["voice", `${(reply.voice || {}).input || "none"}`],
    ["web", web.url ? `${web.url} (${(web.clients || []).length} connected)` : web.error || "off"],
    ["plugins", (reply.plugins || []).map((p) => (p.loaded ? p.name : `${p.name} FAILED`)).join(", ") || "none"],
  ];
  list.replaceChildren(...entries.flatMap(([k, v]) => [...term(k, v)]));
  setLink(link.state, link.detail);
}

function term(key, value) {
  const dt = document.createElement("dt");
  dt.textContent = key;
  const dd = document.createElement("dd");
  dd.textContent = value;
  dd.dataset.key = key;
  return [dt, dd];
}

async function refreshStatus() {
  clearTimeout(statusTimer);
  try {
    const response = await fetch("/api/status");
    renderStatus(await response.json());
  } catch (err) {
    babi.errors.push(`status: ${err}`);
  }
  statusTimer = setTimeout(refreshStatus, 2000);
}

function setLink(state, detail) {
  const pill = $("link");
  pill.dataset.state = state || "";
  pill.textContent = state === "connected" ? "body connected" : `body not connected${detail ? ` (${detail})` : ""}`;
}

function renderEntry(entry) {
  let row = rows.get(entry.id);
  const tbody = $("conversation").tBodies[0];
  if (!row) {
    row = document.createElement("tr");
    row.dataset.id = entry.id;
    row.append(document.createElement("td"), document.createElement("td"), document.createElement("td"));
    tbody.prepend(row);
    rows.set(entry.id, row);
    while (tbody.rows.length > 20) {
      const last = tbody.rows[tbody.rows.length - 1];
      rows.delete(Number(last.dataset.id));
      last.remove();
    }
  }
  const intent = entry.kind === "command" ? `command ${entry.command}` : entry.kind || "...";
  const words = entry.reply === "" ? "(no words)" : entry.reply;
  const reply = entry.reply === null ? "..." : `${words}${entry.emotion ? ` (${entry.emotion})` : ""}`;
  row.cells[0].textContent = entry.text;
  row.cells[1].textContent = intent;
  row.cells[2].textContent = reply;
  row.dataset.kind = entry.kind || "";
  row.dataset.replied = String(entry.reply !== null);
}

function onMessage(message) {
  switch (message.type) {
    case "hello": {
      const commands = message.commands.filter((c) => c.name !== "stop");
      buttons(
        $("commands"),
        commands.map((c) => ({ name: c.name, label: c.phrase, title: `says "${c.phrase}"` })),
        (item) => say(commands.find((c) => c.name === item.name).phrase),
      );
      buttons(
        $("motions"),
        message.motions.map((m) => ({ name: m, label: m.replaceAll("_", " "), title: `plays the motion ${m}` })),
        async (item) => showAnswer(await post("/api/motion", { name: item.name })),
      );
      rows.clear();
      $("conversation").tBodies[0].replaceChildren();
      message.conversation.forEach(renderEntry);
      if (message.status) renderStatus(message.status);
      if (message.body) bodyView.reset(message.body);
      $("body-source").textContent = message.body
        ? message.body.source === "shadow"
          ? "(shadow model: what babi sent the body)"
          : "(emulator)"
        : "";
      refreshStatus();
      break;
    }
    case "body":
      bodyView.update(message);
      mark(message, "body");
      break;
    case "utterance":
      renderEntry(message);
      mark(message, "utterance");
      break;
    case "link":
      setLink(message.state, message.detail);
      mark(message, "link");
      refreshStatus();
      break;
    case "motion_started":
    case "motion_finished":
    case "motion_aborted":
      refreshStatus();
      break;
    default:
      break;
  }
}

connect({
  body: true,
  onMessage,
  onState(online) {
    const pill = $("online");
    pill.dataset.state = online ? "online" : "offline";
    pill.textContent = online ? "online" : "reconnecting";
  },
});
