// The face model of babi/design/face.py, in the browser: genes p1..p6 -> SVG.
// Same geometry, same numbers (the studio tests compare this with the Python SVG).

const SIZE = 200;
const BACKGROUND = "#1d2633";
const SCREEN_EDGE = "#3b4a5e";
const FEATURE = "#f2f2f2";
const PUPIL = "#1d2633";
const MOUTH_FILL = "#c8414f";
const EYE_Y = 88.0;
const EYE_DX = 36.0;
const EYE_RX = 19.0;
const EYE_RY_MAX = 19.0;
const MOUTH_Y = 148.0;
const MOUTH_HALF = 34.0;
const NEUTRAL = 5;
const GENE_MAX = 10;

const f2 = (x) => x.toFixed(2);

export function faceParams(genes) {
  const v = genes.slice(0, 6).map(Number);
  if (v.length !== 6 || v.some((x) => !(x >= 0 && x <= GENE_MAX))) {
    throw new Error(`a face needs genes p1..p6 within 0..10, got ${JSON.stringify(genes)}`);
  }
  const [eye_open, eye_tilt, brow_height, brow_slant, mouth_curve, mouth_open] = v;
  return { eye_open, eye_tilt, brow_height, brow_slant, mouth_curve, mouth_open };
}

// Fig. 44: a is the design, b and c open the mouth further and narrow the eyes.
export function talking(face, frame) {
  if (frame === "a") return face;
  const step = { b: 1, c: 2 }[frame];
  if (step === undefined) throw new Error(`talking frame must be one of a, b, c, got ${frame}`);
  return {
    ...face,
    mouth_open: Math.min(GENE_MAX, face.mouth_open + 2.0 * step),
    eye_open: Math.max(0, face.eye_open - 1.0 * step),
  };
}

function eye(face, side) {
  const cx = SIZE / 2 + side * EYE_DX;
  const ry = 1.5 + ((EYE_RY_MAX - 1.5) * face.eye_open) / GENE_MAX;
  const tilt = (face.eye_tilt - NEUTRAL) * 4.0 * -side;
  const pupilR = Math.min(8.0, ry * 0.75);
  const pupil = ry > 3.0 ? `<circle cx="${f2(cx)}" cy="${f2(EYE_Y)}" r="${f2(pupilR)}" fill="${PUPIL}"/>` : "";
  return (
    `<g transform="rotate(${f2(tilt)} ${f2(cx)} ${f2(EYE_Y)})">` +
    `<ellipse cx="${f2(cx)}" cy="${f2(EYE_Y)}" rx="${f2(EYE_RX)}" ry="${f2(ry)}" fill="${FEATURE}"/>` +
    `${pupil}</g>`
  );
}

function brow(face, side) {
  const cx = SIZE / 2 + side * EYE_DX;
  const baseY = EYE_Y - EYE_RY_MAX - 9.0 - (face.brow_height - NEUTRAL) * 2.6;
  const slant = (face.brow_slant - NEUTRAL) * 2.4;
  const innerX = cx - side * 19.0;
  const outerX = cx + side * 19.0;
  const innerY = baseY + slant;
  const outerY = baseY - 0.5 * slant;
  return (
    `<line x1="${f2(outerX)}" y1="${f2(outerY)}" x2="${f2(innerX)}" y2="${f2(innerY)}" ` +
    `stroke="${FEATURE}" stroke-width="6" stroke-linecap="round"/>`
  );
}

function mouth(face) {
  const cx = SIZE / 2;
  const bend = (face.mouth_curve - NEUTRAL) * 3.2;
  let left = cx - MOUTH_HALF;
  let right = cx + MOUTH_HALF;
  const cornerY = MOUTH_Y - bend;
  const upperCtrl = MOUTH_Y + bend;
  const opening = face.mouth_open * 3.4;
  if (opening < 1.0) {
    return (
      `<path d="M ${f2(left)} ${f2(cornerY)} Q ${f2(cx)} ${f2(upperCtrl)} ${f2(right)} ${f2(cornerY)}" ` +
      `fill="none" stroke="${FEATURE}" stroke-width="5" stroke-linecap="round"/>`
    );
  }
  const half = MOUTH_HALF * (1.0 - (0.25 * face.mouth_open) / GENE_MAX);
  left = cx - half;
  right = cx + half;
  const lifted = upperCtrl - 0.8 * opening;
  const lowerCtrl = upperCtrl + 2.0 * opening;
  return (
    `<path d="M ${f2(left)} ${f2(cornerY)} Q ${f2(cx)} ${f2(lifted)} ${f2(right)} ${f2(cornerY)} ` +
    `Q ${f2(cx)} ${f2(lowerCtrl)} ${f2(left)} ${f2(cornerY)} Z" ` +
    `fill="${MOUTH_FILL}" stroke="${FEATURE}" stroke-width="4" stroke-linejoin="round"/>`
  );
}

export function features(face) {
  return eye(face, -1) + eye(face, 1) + brow(face, -1) + brow(face, 1) + mouth(face);
}

export function faceSvg(genes, { frame = "a", size = SIZE } = {}) {
  const face = talking(faceParams(genes), frame);
  return (
    `<svg xmlns="http://www.w3.org/2000/svg" width="${size}" height="${size}" viewBox="0 0 ${SIZE} ${SIZE}">` +
    `<rect x="4" y="4" width="${SIZE - 8}" height="${SIZE - 8}" rx="26" fill="${BACKGROUND}" ` +
    `stroke="${SCREEN_EDGE}" stroke-width="4"/>` +
    `${features(face)}</svg>`
  );
}
