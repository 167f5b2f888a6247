// The face model of babi/design/face.py, ported line for line so a page draws the same face
// as `babi design show` (tests/web/test_face_model.py compares the two on every shipped
// design, every talking frame and random genes). Change both together.
//
// Eyes are white ellipses with a pupil: p1 sets how open they are, p2 tilts them. Eyebrows
// are bars: p3 raises them, p4 slants them. The mouth is two quadratic curves between its
// corners: p5 bends it, p6 opens it. Talking frames a -> b -> c (thesis Fig. 44) open the
// mouth in steps and narrow the eyes a little.

export const GENE_MIN = 0;
export const GENE_MAX = 10;
export const NEUTRAL = 5;
export const TALK_FRAMES = ["a", "b", "c"];
export const TALK_PERIOD_MS = 450;

export const SIZE = 200;
export const BACKGROUND = "#1d2633";
export const SCREEN_EDGE = "#3b4a5e";
export const FEATURE = "#f2f2f2";
export const PUPIL = "#1d2633";
export const MOUTH_FILL = "#c8414f";

const EYE_Y = 88.0;
const EYE_DX = 36.0;
const EYE_RX = 19.0;
const EYE_RY_MAX = 19.0;
const MOUTH_Y = 148.0;
const MOUTH_HALF = 34.0;

const KEYS = ["eye_open", "eye_tilt", "brow_height", "brow_slant", "mouth_curve", "mouth_open"];

/** p1..p6 (or all ten genes) -> the face's parameters, checked like FaceParams.of. */
export function faceParams(genes) {
  if (!Array.isArray(genes) || genes.length < 6) {
    throw new Error(`a face needs genes p1..p6, got ${JSON.stringify(genes)}`);
  }
  const face = {};
  KEYS.forEach((key, i) => {
    const v = Number(genes[i]);
    if (!(v >= GENE_MIN && v <= GENE_MAX)) {
      throw new Error(`face gene p${i + 1} must be within ${GENE_MIN}..${GENE_MAX}, got ${genes[i]}`);
    }
    face[key] = v;
  });
  return face;
}

/** Fig. 44: a is the designed face, b and c open the mouth further and narrow the eyes. */
export function talking(face, frame) {
  if (frame === "a") return face;
  const step = { b: 1, c: 2 }[frame];
  if (step === undefined) throw new Error(`talking frame must be one of a, b, c, got ${frame}`);
  return {
    ...face,
    mouth_open: Math.min(GENE_MAX, face.mouth_open + 2.0 * step),
    eye_open: Math.max(GENE_MIN, face.eye_open - 1.0 * step),
  };
}

/** A blink: the designed face with the eyelids shut. */
export function blinking(face) {
  return { ...face, eye_open: GENE_MIN };
}

const f2 = (x) => x.toFixed(2);

/** The face's eyes, brows and mouth as SVG markup (the body of face_svg). */
export function featuresSvg(face) {
  return [eye(face, -1), eye(face, +1), brow(face, -1), brow(face, +1), mouth(face)].join("");
}

/** The whole SVG document, as face_svg(genes, frame=...) writes it. */
export function faceSvg(genes, { frame = "a", size = SIZE } = {}) {
  const face = Array.isArray(genes) ? faceParams(genes) : genes;
  return documentSvg(featuresSvg(talking(face, frame)), size);
}

export function screenSvg() {
  return (
    `<rect x="4" y="4" width="${SIZE - 8}" height="${SIZE - 8}" rx="26" fill="${BACKGROUND}" ` +
    `stroke="${SCREEN_EDGE}" stroke-width="4"/>`
  );
}

function documentSvg(body, size) {
  return (
    `<svg xmlns="http://www.w3.org/2000/svg" width="${size}" height="${size}" viewBox="0 0 ${SIZE} ${SIZE}">` +
    screenSvg() +
    `${body}</svg>\n`
  );
}

// `side` -1 is the eye on the viewer's left, whose outer corner is its left end.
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
  // An open mouth narrows a little and its upper lip lifts, so wide open reads as an "O".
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
