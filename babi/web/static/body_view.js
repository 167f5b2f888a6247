// The live body: a top view (path, chassis, wheels, heading) and a side view (legs on the
// lower joint, head on the upper joint, camera, height), drawn from the daemon's body
// frames. The geometry is that of firmware_emulator/render.py.

import { babi } from "/static/stream.js";

const PATH = "#3a7bd5";
const BODY_FILL = "#f4b183";
const BODY_EDGE = "#9c4f1a";
const HEAD = "#2f5597";
const CAMERA = "#7030a0";
const GRID = "#d8dde6";
const ARROW = "#c00000";
const MAX_TRAIL = 20000;

function fitCanvas(canvas) {
  const ratio = window.devicePixelRatio || 1;
  const width = canvas.clientWidth || canvas.width;
  const height = canvas.clientHeight || canvas.height;
  if (canvas.width !== Math.round(width * ratio) || canvas.height !== Math.round(height * ratio)) {
    canvas.width = Math.round(width * ratio);
    canvas.height = Math.round(height * ratio);
  }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
  return { ctx, width, height };
}

export class BodyView {
  constructor(top, side, readout) {
    this.top = top;
    this.side = side;
    this.readout = readout;
    this.params = null;
    this.state = null;
    this.trail = [];
    this.bounds = null;
    this.pending = false;
    babi.body = { frames: 0, drawn: 0, source: null, state: null };
    window.addEventListener("resize", () => this.schedule());
  }

  reset(body) {
    this.params = body.params;
    this.trail = body.trail.map(([, x, y]) => [x, y]);
    this.bounds = null;
    babi.body.source = body.source;
    this.update(body.state, false);
  }

  update(state, count = true) {
    this.state = state;
    const last = this.trail[this.trail.length - 1];
    if (!last || Math.hypot(last[0] - state.x_m, last[1] - state.y_m) > 0.0005) {
      this.trail.push([state.x_m, state.y_m]);
      if (this.trail.length > MAX_TRAIL) this.trail.splice(0, this.trail.length - MAX_TRAIL);
    }
    if (count) babi.body.frames += 1;
    babi.body.state = state;
    this.schedule();
  }

  schedule() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => {
      this.pending = false;
      if (!this.params || !this.state) return;
      this.drawTop();
      this.drawSide();
      this.drawReadout();
      babi.body.drawn += 1;
    });
  }

  outline(x, y, headingDeg) {
    const p = this.params;
    const c = Math.cos((headingDeg * Math.PI) / 180);
    const s = Math.sin((headingDeg * Math.PI) / 180);
    const front = (p.length_mm / 2 - p.axle_offset_mm) / 1000;
    const back = -(p.length_mm / 2 + p.axle_offset_mm) / 1000;
    const half = p.width_mm / 2000;
    const local = [
      [front, half],
      [back, half],
      [back, -half],
      [front, -half],
    ];
    return local.map(([u, v]) => [x + c * u - s * v, y + s * u + c * v]);
  }

  drawTop() {
    const { ctx, width, height } = fitCanvas(this.top);
    const st = this.state;
    const corners = this.outline(st.x_m, st.y_m, st.heading_deg);
    const points = this.trail.concat(corners);
    let [x0, y0, x1, y1] = this.bounds || [Infinity, Infinity, -Infinity, -Infinity];
    for (const [x, y] of points) {
      x0 = Math.min(x0, x);
      y0 = Math.min(y0, y);
      x1 = Math.max(x1, x);
      y1 = Math.max(y1, y);
    }
    this.bounds = [x0, y0, x1, y1];
    const span = Math.max(x1 - x0, y1 - y0, 0.4) + 0.15;
    const cx = (x0 + x1) / 2;
    const cy = (y0 + y1) / 2;
    const scale = Math.min(width, height) / span;
    const px = (x) => width / 2 + (x - cx) * scale;
    const py = (y) => height / 2 - (y - cy) * scale;

    ctx.clearRect(0, 0, width, height);
    ctx.fillStyle = "#fbfcfe";
    ctx.fillRect(0, 0, width, height);
    ctx.strokeStyle = GRID;
    ctx.lineWidth = 1;
    const step = 0.1;
    for (let g = Math.floor((cx - span) / step) * step; g < cx + span; g += step) {
      ctx.beginPath();
      ctx.moveTo(px(g), 0);
      ctx.lineTo(px(g), height);
      ctx.stroke();
    }
    for (let g = Math.floor((cy - span) / step) * step; g < cy + span; g += step) {
      ctx.beginPath();
      ctx.moveTo(0, py(g));
      ctx.lineTo(width, py(g));
      ctx.stroke();
    }
    if (this.trail.length > 1) {
      ctx.strokeStyle = PATH;
      ctx.lineWidth = 2.5;
      ctx.beginPath();
      this.trail.forEach(([x, y], i) => (i ? ctx.lineTo(px(x), py(y)) : ctx.moveTo(px(x), py(y))));
      ctx.stroke();
    }
    ctx.fillStyle = BODY_FILL;
    ctx.strokeStyle = BODY_EDGE;
    ctx.lineWidth = 2;
    ctx.beginPath();
    corners.forEach(([x, y], i) => (i ? ctx.lineTo(px(x), py(y)) : ctx.moveTo(px(x), py(y))));
    ctx.closePath();
    ctx.fill();
    ctx.stroke();
    const h = (st.heading_deg * Math.PI) / 180;
    const half = this.params.track_mm / 2000;
    ctx.fillStyle = "#262626";
    for (const side of [1, -1]) {
      const wx = st.x_m - Math.sin(h) * half * side;
      const wy = st.y_m + Math.cos(h) * half * side;
      ctx.beginPath();
      ctx.arc(px(wx), py(wy), Math.max(3, 0.008 * scale), 0, 2 * Math.PI);
      ctx.fill();
    }
    const tipX = st.x_m + Math.cos(h) * 0.07;
    const tipY = st.y_m + Math.sin(h) * 0.07;
    ctx.strokeStyle = ARROW;
    ctx.fillStyle = ARROW;
    ctx.lineWidth = 2.5;
    ctx.beginPath();
    ctx.moveTo(px(st.x_m), py(st.y_m));
    ctx.lineTo(px(tipX), py(tipY));
    ctx.stroke();
    const a = Math.atan2(-(tipY - st.y_m), tipX - st.x_m);
    ctx.beginPath();
    ctx.moveTo(px(tipX), py(tipY));
    ctx.lineTo(px(tipX) - 10 * Math.cos(a - 0.4), py(tipY) - 10 * Math.sin(a - 0.4));
    ctx.lineTo(px(tipX) - 10 * Math.cos(a + 0.4), py(tipY) - 10 * Math.sin(a + 0.4));
    ctx.closePath();
    ctx.fill();
    ctx.fillStyle = "#555";
    ctx.font = "12px system-ui, sans-serif";
    ctx.fillText("top view (grid 10 cm)", 8, 16);
  }

  drawSide() {
    const { ctx, width, height } = fitCanvas(this.side);
    const p = this.params;
    const st = this.state;
    const halfLen = p.length_mm / 2;
    const xMin = -halfLen - 20;
    const xMax = halfLen + 40;
    const yMin = -5;
    const yMax = 200;
    const scale = Math.min(width / (xMax - xMin), height / (yMax - yMin));
    const ox = (width - (xMax - xMin) * scale) / 2;
    const px = (x) => ox + (x - xMin) * scale;
    const py = (y) => height - (y - yMin) * scale;
    const rad = Math.PI / 180;
    const lower = st.lower_joint_deg * rad;
    const upper = st.upper_joint_deg * rad;
    const hipY = p.leg_length_mm * Math.sin(lower);
    const footX = halfLen - p.leg_length_mm * Math.cos(lower);
    const hinge = [halfLen, hipY + p.closed_height_mm];
    const tip = [hinge[0] - p.head_rise_mm * Math.cos(upper), hinge[1] + p.head_rise_mm * Math.sin(upper)];
    const cameraY = tip[1] + 15 * st.camera_lift;

    ctx.clearRect(0, 0, width, height);
    ctx.fillStyle = "#fbfcfe";
    ctx.fillRect(0, 0, width, height);
    ctx.strokeStyle = "#999";
    ctx.lineWidth = 1;
    ctx.setLineDash([3, 4]);
    ctx.fillStyle = "#777";
    ctx.font = "11px system-ui, sans-serif";
    for (const [level, name] of [
      [p.closed_height_mm, "closed 36 mm"],
      [170, "open 170 mm"],
    ]) {
      ctx.beginPath();
      ctx.moveTo(px(xMin), py(level));
      ctx.lineTo(px(xMax), py(level));
      ctx.stroke();
      ctx.fillText(name, px(xMin) + 4, py(level) - 3);
    }
    ctx.setLineDash([]);
    ctx.strokeStyle = ARROW;
    ctx.beginPath();
    ctx.moveTo(px(xMin), py(st.height_mm));
    ctx.lineTo(px(xMax), py(st.height_mm));
    ctx.stroke();
    ctx.strokeStyle = "#4d4d4d";
    ctx.beginPath();
    ctx.moveTo(px(xMin), py(0));
    ctx.lineTo(px(xMax), py(0));
    ctx.stroke();
    const line = (a, b, color, w) => {
      ctx.strokeStyle = color;
      ctx.lineWidth = w;
      ctx.lineCap = "round";
      ctx.beginPath();
      ctx.moveTo(px(a[0]), py(a[1]));
      ctx.lineTo(px(b[0]), py(b[1]));
      ctx.stroke();
    };
    line([footX, 0], [halfLen, hipY], "#262626", 4);
    ctx.fillStyle = BODY_FILL;
    ctx.strokeStyle = BODY_EDGE;
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.rect(px(-halfLen), py(hipY + p.closed_height_mm), (2 * halfLen) * scale, p.closed_height_mm * scale);
    ctx.fill();
    ctx.stroke();
    line(hinge, tip, HEAD, 6);
    line(tip, [tip[0], cameraY], CAMERA, 3);
    ctx.fillStyle = CAMERA;
    ctx.beginPath();
    ctx.arc(px(tip[0]), py(cameraY), 4, 0, 2 * Math.PI);
    ctx.fill();
    ctx.fillStyle = "#555";
    ctx.font = "12px system-ui, sans-serif";
    ctx.fillText(`side view: height ${st.height_mm.toFixed(0)} mm (${st.form})`, 8, 16);
  }

  drawReadout() {
    const st = this.state;
    const running = Object.entries(st.motors || {})
      .filter(([, v]) => v !== "stop")
      .map(([k, v]) => `${k} ${v}`);
    this.readout.textContent =
      `x ${st.x_m.toFixed(3)} m, y ${st.y_m.toFixed(3)} m, heading ${st.heading_deg.toFixed(1)} deg · ` +
      `lower ${st.lower_joint_deg.toFixed(1)} deg, upper ${st.upper_joint_deg.toFixed(1)} deg, ` +
      `camera ${st.camera_lift.toFixed(2)} · motors: ${running.join(", ") || "all stopped"}`;
  }
}
