// shbake's preview camera (src/render/camera.rs `Camera::framing`), reproduced in JavaScript so a
// three.js page can show an asset from exactly the view of `shbake render`. Pure math, no three.js.

export const FRAMING_FOV_Y_DEG = 45;
export const FRAMING_AZIMUTH_DEG = 35;
export const FRAMING_ELEVATION_DEG = 25;
export const FRAMING_MARGIN = 1.05;

const f32 = Math.fround;
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const normalize = (a) => {
  const l = Math.hypot(a[0], a[1], a[2]);
  return [a[0] / l, a[1] / l, a[2] / l];
};

/**
 * A three-quarter view of the box [min, max] for an image of `aspect` = width / height: azimuth
 * 35° from +Z toward +X, elevation 25°, vertical fov 45°, at the smallest distance that keeps all
 * eight corners inside the image shrunk by 1.05 (camera.rs has the derivation). Returns
 * `{ eye, target, up, fov, near, far }` rounded to f32 as the Rust struct stores them; feed them
 * to `PerspectiveCamera(fov, aspect, near, far)`, `position.set(...eye)`, `lookAt(...target)`.
 * @param {number[]} min @param {number[]} max @param {number} aspect
 */
export function framing(min, max, aspect) {
  let lo = min, hi = max;
  const valid = [...lo, ...hi].every(Number.isFinite) && lo.every((v, i) => v <= hi[i]);
  if (!valid) {
    lo = [-0.5, -0.5, -0.5];
    hi = [0.5, 0.5, 0.5];
  }
  const centre = lo.map((v, i) => 0.5 * (v + hi[i]));
  let half = lo.map((v, i) => 0.5 * (hi[i] - v));
  let radius = Math.hypot(...half);
  if (Number.isNaN(radius) || radius <= 0 || !Number.isFinite(radius)) half = [1, 1, 1];
  radius = Math.hypot(...half);
  const asp = Number.isFinite(aspect) && aspect > 0 ? f32(aspect) : 1;
  const tanY = Math.tan(0.5 * ((FRAMING_FOV_Y_DEG * Math.PI) / 180));
  const tanX = tanY * asp;
  const az = (FRAMING_AZIMUTH_DEG * Math.PI) / 180;
  const el = (FRAMING_ELEVATION_DEG * Math.PI) / 180;
  const back = [Math.sin(az) * Math.cos(el), Math.sin(el), Math.cos(az) * Math.cos(el)];
  const right = normalize(cross([0, 1, 0], back));
  const up = cross(back, right);
  let distance = 0;
  const zs = [];
  for (let k = 0; k < 8; k++) {
    const s = (bit) => (k & bit ? 1 : -1);
    const o = [s(1) * half[0], s(2) * half[1], s(4) * half[2]];
    const x = dot(o, right), y = dot(o, up), z = dot(o, back);
    const need = Math.max(Math.abs(x) / tanX, Math.abs(y) / tanY) * FRAMING_MARGIN + z;
    distance = Math.max(distance, need);
    zs.push(z);
  }
  const zMax = Math.max(...zs), zMin = Math.min(...zs);
  distance = Math.max(distance, zMax + 0.05 * radius);
  const eye = centre.map((c, i) => f32(c + distance * back[i]));
  return {
    eye,
    target: centre.map(f32),
    up: [0, 1, 0],
    fov: FRAMING_FOV_Y_DEG,
    near: f32(0.5 * (distance - zMax)),
    far: f32(2 * (distance - zMin)),
  };
}
