// The face page: BaBi's designed face for the current emotion, drawn with the face model
// (face.js, the port of babi/design/face.py). It blinks at rest, goes through the talking
// frames a -> b -> c exactly while speech plays (speaking_started .. speaking_finished,
// thesis Fig. 44), shows the emotion an answer carries and follows the face stage back to
// neutral, and says when the body is not connected. ?emotion=NAME pins a design.

import { TALK_PERIOD_MS, blinking, faceParams, featuresSvg, screenSvg, talking } from "/static/face.js";
import { babi, connect, mark } from "/static/stream.js";

const svg = document.getElementById("face");
const features = document.getElementById("features");
const banner = document.getElementById("banner");
const pinned = new URLSearchParams(location.search).get("emotion");

const state = {
  designs: {},
  emotion: null,
  genes: null,
  speaking: false,
  frame: "a",
  blink: false,
  online: false,
  link: null,
  linkDetail: "",
  period: TALK_PERIOD_MS,
};
let talkTimer = null;

document.getElementById("screen").innerHTML = screenSvg();

function render() {
  if (!state.genes) return;
  let face = faceParams(state.genes);
  let frame = "a";
  if (state.speaking) {
    face = talking(face, state.frame);
    frame = state.frame;
  } else if (state.blink) {
    face = blinking(face);
    frame = "blink";
  }
  features.innerHTML = featuresSvg(face);
  svg.dataset.emotion = state.emotion || "";
  svg.dataset.frame = frame;
  svg.dataset.speaking = String(state.speaking);
}

function renderBanner() {
  let text = "";
  let detail = "";
  if (!state.online) text = "babi is not reachable - reconnecting";
  else if (state.link && state.link !== "connected") {
    text = "body not connected";
    detail = state.linkDetail;
  }
  const title = document.createElement("strong");
  title.textContent = text;
  const small = document.createElement("small");
  small.textContent = detail;
  banner.replaceChildren(title, ...(detail ? [small] : []));
  banner.hidden = !text;
  document.body.classList.toggle("no-body", Boolean(text));
  svg.dataset.link = state.online ? state.link || "" : "offline";
}

function setEmotion(name, genes) {
  if (pinned && state.designs[pinned]) {
    name = pinned;
    genes = state.designs[pinned];
  }
  if (!genes) return false;
  const changed = name !== state.emotion || String(genes) !== String(state.genes);
  state.emotion = name;
  state.genes = genes;
  return changed;
}

function startTalking() {
  state.speaking = true;
  state.frame = "b"; // a is the face at rest, so talking shows at once
  clearInterval(talkTimer);
  talkTimer = setInterval(() => {
    state.frame = { a: "b", b: "c", c: "a" }[state.frame];
    render();
  }, state.period);
}

function stopTalking() {
  state.speaking = false;
  state.frame = "a";
  clearInterval(talkTimer);
  talkTimer = null;
}

function scheduleBlink() {
  setTimeout(() => {
    if (!state.speaking) {
      state.blink = true;
      render();
      setTimeout(() => {
        state.blink = false;
        render();
      }, 140);
    }
    scheduleBlink();
  }, 2500 + Math.random() * 3500);
}

function onMessage(message) {
  switch (message.type) {
    case "hello": {
      const face = message.face;
      if (face) {
        state.designs = face.designs;
        state.period = face.talk_period_ms || TALK_PERIOD_MS;
        setEmotion(face.emotion, face.genes);
        if (face.speaking && !state.speaking) startTalking();
        if (!face.speaking && state.speaking) stopTalking();
      }
      const link = message.status && message.status.body && message.status.body.link;
      if (link) {
        state.link = link.state;
        state.linkDetail = link.detail || "";
      }
      render();
      renderBanner();
      break;
    }
    case "reply":
      // The answer's emotion shows as soon as the answer is there, before its speech starts;
      // the face stage's own "face" event, which follows, is the authority.
      if (message.emotion && state.designs[message.emotion] && setEmotion(message.emotion, state.designs[message.emotion])) {
        render();
        mark(message, "emotion");
      }
      break;
    case "face":
      if (message.genes) state.designs[message.emotion] = message.genes;
      if (setEmotion(message.emotion, message.genes)) {
        render();
        mark(message, "emotion");
      }
      break;
    case "speaking_started":
      startTalking();
      render();
      mark(message, "mouth");
      break;
    case "speaking_finished":
      stopTalking();
      render();
      mark(message, "mouth");
      break;
    case "link":
      state.link = message.state;
      state.linkDetail = message.detail || "";
      renderBanner();
      mark(message, "link");
      break;
    default:
      break;
  }
}

connect({
  body: false,
  onMessage,
  onState(online) {
    state.online = online;
    if (!online && state.speaking) {
      stopTalking();
      render();
    }
    renderBanner();
  },
});

// A tap asks for full screen (browsers allow it only after a gesture) and keeps the
// screen awake where the browser can (a secure context: https, or 127.0.0.1 on the phone).
document.addEventListener("click", async () => {
  try {
    if (!document.fullscreenElement && document.documentElement.requestFullscreen) {
      await document.documentElement.requestFullscreen({ navigationUI: "hide" });
    }
    if (navigator.wakeLock) await navigator.wakeLock.request("screen");
  } catch (err) {
    babi.errors.push(`full screen / wake lock: ${err}`);
  }
});

scheduleBlink();
