// The /events websocket, reconnecting with backoff, and the page's latency marks.
//
// Every message that changes the page is marked with the time it was applied and the
// time of the next animation frame (when the change is on screen), next to the server's
// `wall` time of the event: window.babi.marks, read by the tests and
// benchmarks/web_latency.py.

const MAX_MARKS = 2000;

export const babi = (window.babi = window.babi || { marks: [], errors: [] });

export function nowWall() {
  return (performance.timeOrigin + performance.now()) / 1000;
}

/** Record that `message` changed the page now; the paint time is filled in on the next frame. */
export function mark(message, what) {
  if (typeof message.wall !== "number") return;
  const entry = { type: message.type, what, wall: message.wall, applied: nowWall(), painted: null };
  babi.marks.push(entry);
  if (babi.marks.length > MAX_MARKS) babi.marks.splice(0, babi.marks.length - MAX_MARKS);
  requestAnimationFrame(() => {
    entry.painted = nowWall();
  });
}

/**
 * Open the event stream; `onMessage(msg)` for each message, `onState(connected)` when the
 * connection comes or goes. Returns {send(obj)} for requests on the socket.
 */
export function connect({ body = true, onMessage, onState }) {
  const scheme = location.protocol === "https:" ? "wss" : "ws";
  const url = `${scheme}://${location.host}/events${body ? "" : "?body=0"}`;
  let socket = null;
  let wait = 500;
  let nextId = 1;

  function open() {
    socket = new WebSocket(url);
    socket.addEventListener("open", () => {
      wait = 500;
      onState(true);
    });
    socket.addEventListener("message", (event) => {
      let message;
      try {
        message = JSON.parse(event.data);
      } catch (err) {
        babi.errors.push(`unreadable message: ${err}`);
        return;
      }
      onMessage(message);
    });
    socket.addEventListener("close", () => {
      onState(false);
      setTimeout(open, wait);
      wait = Math.min(wait * 2, 5000);
    });
  }
  open();
  return {
    send(request) {
      if (!socket || socket.readyState !== WebSocket.OPEN) return null;
      const id = nextId++;
      socket.send(JSON.stringify({ id, ...request }));
      return id;
    },
  };
}
