// The body wireframe of babi/design/wireframe.py in the browser: 32 lines, 122 vertices,
// posed by the two joints, with the design's own eyes and mouth, rotated and projected.
// Same vertices in the same order as the Python model (the studio tests compare them).

const WIDTH = 83.2;
const LENGTH = 160.0;
const PLATE = 12.0;
const WHEEL_R = 9.0;
const CIRCLE_N = 18;
const EYE_N = 12;
const MOUTH_N = 8;
const EYE_X = 18.0;
const EYE_Y = 100.0;
const EYE_RX = 8.0;
const MOUTH_Y = 74.0;
const MOUTH_HALF = 22.0;
const NEUTRAL = 5;
const GENE_MAX = 10;

const rad = (deg) => (deg * Math.PI) / 180;

function rotX(deg) {
  const c = Math.cos(rad(deg));
  const s = Math.sin(rad(deg));
  return [
    [1, 0, 0],
    [0, c, -s],
    [0, s, c],
  ];
}

function rotZ(deg) {
  const c = Math.cos(rad(deg));
  const s = Math.sin(rad(deg));
  return [
    [c, -s, 0],
    [s, c, 0],
    [0, 0, 1],
  ];
}

function matmul(a, b) {
  return a.map((row) => [0, 1, 2].map((j) => row[0] * b[0][j] + row[1] * b[1][j] + row[2] * b[2][j]));
}

function apply(m, p) {
  return [
    m[0][0] * p[0] + m[0][1] * p[1] + m[0][2] * p[2],
    m[1][0] * p[0] + m[1][1] * p[1] + m[1][2] * p[2],
    m[2][0] * p[0] + m[2][1] * p[1] + m[2][2] * p[2],
  ];
}

const add = (p, q) => [p[0] + q[0], p[1] + q[1], p[2] + q[2]];

function plateCorners(length, thickness) {
  const w = WIDTH / 2;
  const bottom = [
    [-w, 0, 0],
    [w, 0, 0],
    [w, length, 0],
    [-w, length, 0],
  ];
  return bottom.concat(bottom.map(([x, y]) => [x, y, thickness]));
}

class Builder {
  constructor() {
    this.points = [];
    this.lines = [];
  }
  add(pts) {
    const start = this.points.length;
    this.points.push(...pts);
    return pts.map((_, k) => start + k);
  }
  box(corners) {
    const i = this.add(corners);
    this.lines.push([i[0], i[1], i[2], i[3], i[0]]);
    this.lines.push([i[4], i[5], i[6], i[7], i[4]]);
    for (let k = 0; k < 4; k++) this.lines.push([i[k], i[k + 4]]);
  }
  loop(pts, closed = true) {
    const i = this.add(pts);
    this.lines.push(closed ? i.concat([i[0]]) : i);
  }
}

export function bodyModel(lowerDeg = 0, upperDeg = 0, face = null) {
  const g = face ? face.slice(0, 6).map(Number) : [5, 5, 5, 5, 5, 5];
  const [eyeOpen, eyeTilt, , , mouthCurve, mouthOpen] = g;
  const b = new Builder();
  const lift = WHEEL_R;
  b.box(plateCorners(LENGTH, PLATE).map((p) => add(p, [0, 0, lift])));
  for (const [wx, wy] of [
    [-WIDTH / 2 - 2, 25.0],
    [WIDTH / 2 + 2, 25.0],
    [0.0, LENGTH - 20.0],
  ]) {
    const circle = [];
    for (let k = 0; k < CIRCLE_N; k++) {
      const t = (2 * Math.PI * k) / CIRCLE_N;
      circle.push([wx, wy + WHEEL_R * Math.cos(t), WHEEL_R + WHEEL_R * Math.sin(t)]);
    }
    b.loop(circle);
  }
  const lowerPivot = [0.0, LENGTH, lift + PLATE];
  const rLower = rotX(-lowerDeg);
  b.box(plateCorners(LENGTH, PLATE).map((p) => add(apply(rLower, [p[0], p[1] - LENGTH, p[2]]), lowerPivot)));
  const upperPivot = add(apply(rLower, [0.0, -LENGTH, PLATE]), lowerPivot);
  const rUpper = matmul(rLower, rotX(upperDeg));
  const place = (p) => add(apply(rUpper, p), upperPivot);
  b.box(plateCorners(LENGTH, PLATE).map((p) => place([p[0], p[1], -p[2] + PLATE])));
  b.box(plateCorners(16.0, 8.0).map((p) => place([p[0] * 0.25, p[1] + LENGTH - 18.0, p[2] + PLATE])));
  const ry = 1.0 + (6.0 * eyeOpen) / GENE_MAX;
  const tilt = rad((eyeTilt - NEUTRAL) * 4.0);
  for (const side of [-1.0, 1.0]) {
    const a = side * tilt;
    const eye = [];
    for (let k = 0; k < EYE_N; k++) {
      const t = (2 * Math.PI * k) / EYE_N;
      const ex = EYE_RX * Math.cos(t);
      const ey = ry * Math.sin(t);
      eye.push(place([side * EYE_X + ex * Math.cos(a) - ey * Math.sin(a), EYE_Y + ex * Math.sin(a) + ey * Math.cos(a), -0.5]));
    }
    b.loop(eye);
  }
  const half = MOUTH_HALF * (1.0 - (0.25 * mouthOpen) / GENE_MAX);
  const bend = (mouthCurve - NEUTRAL) * 1.6;
  const mouth = [];
  for (let k = 0; k < MOUTH_N; k++) {
    const u = -1.0 + (2.0 * k) / (MOUTH_N - 1);
    mouth.push(place([half * u, MOUTH_Y + bend * (u * u - 0.5), -0.5]));
  }
  b.loop(mouth, false);
  for (const pivot of [lowerPivot, upperPivot]) {
    b.loop(
      [
        [pivot[0] - (WIDTH / 2 + 6), pivot[1], pivot[2]],
        [pivot[0] + (WIDTH / 2 + 6), pivot[1], pivot[2]],
      ],
      false,
    );
  }
  return { vertices: b.points, lines: b.lines };
}

// Pinhole projection after yaw (about z) then pitch (about x), as wireframe.project does.
export function project(model, { yaw = 35.0, pitch = 20.0, distance = 600.0, focal = 600.0 } = {}) {
  const v = model.vertices;
  const lo = [0, 1, 2].map((k) => Math.min(...v.map((p) => p[k])));
  const hi = [0, 1, 2].map((k) => Math.max(...v.map((p) => p[k])));
  const centre = [0, 1, 2].map((k) => (lo[k] + hi[k]) / 2);
  const r = matmul(rotX(pitch), rotZ(yaw));
  return v.map((p) => {
    const q = apply(r, [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]]);
    const scale = focal / (q[1] + distance);
    return [q[0] * scale, -q[2] * scale];
  });
}

export function draw(canvas, model, view) {
  const ctx = canvas.getContext("2d");
  const size = Math.min(canvas.width, canvas.height);
  const pts = project(model, view);
  const k = size / 2 / 230.0;
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  ctx.strokeStyle = "#2b6cb0";
  ctx.lineWidth = 1.4;
  ctx.lineJoin = "round";
  for (const line of model.lines) {
    ctx.beginPath();
    line.forEach((i, j) => {
      const x = pts[i][0] * k + canvas.width / 2;
      const y = pts[i][1] * k + canvas.height / 2;
      if (j === 0) ctx.moveTo(x, y);
      else ctx.lineTo(x, y);
    });
    ctx.stroke();
  }
  return pts;
}
