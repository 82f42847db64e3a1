// EXT_sh_radiance_transfer: the pure math and JSON handling of the three.js plugin (no three.js
// import, so Node can test it directly). Equation numbers refer to ../README.md.

/** The extension's name. */
export const EXTENSION_NAME = 'EXT_sh_radiance_transfer';
/** The only basis the extension defines (README "Basis and axis convention"). */
export const BASIS = 'real-condon-shortley-y-up';

/**
 * Real SH with Condon–Shortley phase, eq. (1)–(3), for all n² functions of `bands` bands at the
 * unit glTF direction (X, Y, Z); index i = l(l+1)+m. The basis frame is (x, y, z) = (Z, X, Y), so
 * cos θ = Y and x + i·y = sin θ·e^{iφ} = Z + i·X. Uses P̄_l^m = P_l^m / sin^m θ (a polynomial in
 * cos θ, CS phase included) with the standard three-term recurrence, and
 * sin^m θ·(cos mφ, sin mφ) = (Re, Im) of (x + i y)^m.
 * @param {number} bands
 * @param {number} X @param {number} Y @param {number} Z
 * @param {Float64Array|number[]} [out]
 */
export function shEval(bands, X, Y, Z, out = new Float64Array(bands * bands)) {
  const x = Z, y = X, z = Y;
  // (x + i y)^m for m = 0 … bands-1.
  let re = 1, im = 0;
  for (let m = 0; m < bands; m++) {
    // P̄_m^m = (−1)^m (2m−1)!!
    let pmm = 1;
    for (let k = 1; k <= m; k++) pmm *= -(2 * k - 1);
    let pPrev = 0, p = pmm;
    for (let l = m; l < bands; l++) {
      if (l === m + 1) {
        pPrev = p;
        p = z * (2 * m + 1) * pmm;
      } else if (l > m + 1) {
        const next = ((2 * l - 1) * z * p - (l + m - 1) * pPrev) / (l - m);
        pPrev = p;
        p = next;
      }
      const k = normalisation(l, m);
      if (m === 0) {
        out[l * (l + 1)] = k * p;
      } else {
        out[l * (l + 1) + m] = Math.SQRT2 * k * re * p;
        out[l * (l + 1) - m] = Math.SQRT2 * k * im * p;
      }
    }
    const r = re * x - im * y;
    im = re * y + im * x;
    re = r;
  }
  return out;
}

/** K_l^m = sqrt((2l+1)/(4π)·(l−m)!/(l+m)!), eq. (2), m ≥ 0. */
export function normalisation(l, m) {
  let ratio = 1; // (l−m)!/(l+m)!
  for (let k = l - m + 1; k <= l + m; k++) ratio /= k;
  return Math.sqrt(((2 * l + 1) / (4 * Math.PI)) * ratio);
}

/** Fixed, well-spread unit directions (spherical Fibonacci) used to fit rotation matrices. */
function fitDirections(count) {
  const dirs = [];
  const golden = Math.PI * (3 - Math.sqrt(5));
  for (let k = 0; k < count; k++) {
    const y = 1 - (2 * (k + 0.5)) / count;
    const r = Math.sqrt(Math.max(0, 1 - y * y));
    const a = golden * k + 0.3;
    dirs.push([r * Math.cos(a), y, r * Math.sin(a)]);
  }
  return dirs;
}

/** Solves the symmetric positive definite system A X = B in place (Gaussian elimination, partial pivoting). */
function solve(A, B, n, cols) {
  for (let c = 0; c < n; c++) {
    let piv = c;
    for (let r = c + 1; r < n; r++) if (Math.abs(A[r][c]) > Math.abs(A[piv][c])) piv = r;
    [A[c], A[piv]] = [A[piv], A[c]];
    [B[c], B[piv]] = [B[piv], B[c]];
    const d = A[c][c];
    if (!(Math.abs(d) > 1e-12)) throw new Error('SH rotation fit: singular system');
    for (let r = 0; r < n; r++) {
      if (r === c) continue;
      const f = A[r][c] / d;
      if (f === 0) continue;
      for (let k = c; k < n; k++) A[r][k] -= f * A[c][k];
      for (let k = 0; k < cols; k++) B[r][k] -= f * B[c][k];
    }
  }
  for (let r = 0; r < n; r++) for (let k = 0; k < cols; k++) B[r][k] /= A[r][r];
  return B;
}

/**
 * The SH rotation of band l for the 3×3 rotation `R` (row-major, glTF axes): the (2l+1)² matrix
 * M with y_i(R ω) = Σ_j M_ij y_j(ω) for i, j in band l, so that an environment rotated by R,
 * L'(ω) = L(R⁻¹ω), has coefficients L'_i = Σ_j M_ij L_j (substitute ω = Rω' in eq. 4). Each band
 * is closed under rotation, so M is found exactly (up to rounding) by least squares on 4(2l+1)
 * directions d_k: M = B Aᵀ (A Aᵀ)⁻¹ with A_jk = y_j(d_k), B_ik = y_i(R d_k).
 * @param {number} l band
 * @param {number[]} R row-major 3×3 rotation
 * @returns {number[][]} M[i][j], indices relative to the band (m + l)
 */
export function bandRotation(l, R) {
  const n = 2 * l + 1;
  const dirs = fitDirections(4 * n);
  const bands = l + 1;
  const tmp = new Float64Array(bands * bands);
  const base = l * l;
  const A = [], Bm = [];
  for (const [x, y, z] of dirs) {
    shEval(bands, x, y, z, tmp);
    A.push(Array.from(tmp.subarray(base, base + n)));
    const rx = R[0] * x + R[1] * y + R[2] * z;
    const ry = R[3] * x + R[4] * y + R[5] * z;
    const rz = R[6] * x + R[7] * y + R[8] * z;
    shEval(bands, rx, ry, rz, tmp);
    Bm.push(Array.from(tmp.subarray(base, base + n)));
  }
  // Normal equations: (A Aᵀ) Mᵀ = A Bᵀ, with A as rows of directions here (K × n).
  const AtA = [], AtB = [];
  for (let j = 0; j < n; j++) {
    AtA.push(new Array(n).fill(0));
    AtB.push(new Array(n).fill(0));
    for (let k = 0; k < dirs.length; k++) {
      for (let q = 0; q < n; q++) {
        AtA[j][q] += A[k][j] * A[k][q];
        AtB[j][q] += A[k][j] * Bm[k][q];
      }
    }
  }
  const Mt = solve(AtA, AtB, n, n); // Mt[j][i] = M[i][j]
  const M = [];
  for (let i = 0; i < n; i++) M.push(Mt.map((row) => row[i]));
  return M;
}

/**
 * Rotates RGB coefficients `coeffs` (array of [r, g, b], index order) of `bands` bands by the
 * 3×3 rotation R (row-major): the coefficients of L'(ω) = L(R⁻¹ω) (the convention of the
 * extension's `rotation` and of `shbake --rotate-y`).
 */
export function rotateCoefficients(coeffs, bands, R) {
  const out = coeffs.map((c) => [c[0], c[1], c[2]]);
  for (let l = 1; l < bands; l++) {
    const M = bandRotation(l, R);
    const base = l * l, n = 2 * l + 1;
    for (let i = 0; i < n; i++) {
      const acc = [0, 0, 0];
      for (let j = 0; j < n; j++) {
        const c = coeffs[base + j];
        if (!c) continue;
        for (let ch = 0; ch < 3; ch++) acc[ch] += M[i][j] * c[ch];
      }
      out[base + i] = acc;
    }
  }
  return out;
}

/** Row-major 3×3 rotation of a unit quaternion [x, y, z, w]. */
export function quaternionToMatrix([x, y, z, w]) {
  const s = 2 / (x * x + y * y + z * z + w * w || 1);
  return [
    1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w),
    s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w),
    s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y),
  ];
}

/** Row-major rotation about +Y by `deg` degrees (counter-clockwise seen from above, right-handed). */
export function rotationY(deg) {
  const a = (deg * Math.PI) / 180;
  const c = Math.cos(a), s = Math.sin(a);
  return [c, 0, s, 0, 1, 0, -s, 0, c];
}

const PACKINGS = { texcoord: { components: 2, type: 'VEC2' }, custom: { components: 4, type: 'VEC4' } };

/**
 * Checks a primitive's extension object against the root's environments and the primitive's
 * attributes (README "Extending Primitives"); returns `{ plan }` or `{ error }` (a message; the
 * plugin then keeps the primitive's own material).
 * @param {object} ext  primitives[i].extensions.EXT_sh_radiance_transfer
 * @param {object|undefined} root  extensions.EXT_sh_radiance_transfer of the asset
 * @param {object} primitive  the glTF primitive (for `attributes`)
 * @param {object[]} accessors  the asset's accessors
 */
export function planPrimitive(ext, root, primitive, accessors) {
  if (!ext || typeof ext !== 'object') return { error: 'extension object missing' };
  const bands = ext.bands;
  if (!Number.isInteger(bands) || bands < 1) return { error: `bands ${bands} must be an integer ≥ 1` };
  const packing = PACKINGS[ext.packing];
  if (!packing) return { error: `unknown packing ${JSON.stringify(ext.packing)}` };
  // "channels" (README "Interreflected transfer"): 1 (absent) = one transfer for R, G and B;
  // 3 = coefficient-major RGB triples, value 3i + c is coefficient i of channel c (eq. 13).
  const channels = ext.channels ?? 1;
  if (channels !== 1 && channels !== 3) return { error: `channels ${JSON.stringify(ext.channels)} must be 1 or 3` };
  const n2 = bands * bands;
  // Baked lights (README "Lights"): slot k is value channels·n² + k of the packing rule (eq. 10).
  const slots = ext.lights ?? [];
  if (!Array.isArray(slots)) return { error: 'lights must be an array' };
  const values = channels * n2 + slots.length;
  const need = Math.ceil(values / packing.components);
  if (!Array.isArray(ext.attributes) || ext.attributes.length !== need) {
    const what = channels === 3 ? ` and 3 channels` : '';
    const lit = slots.length ? ` and ${slots.length} baked light${slots.length > 1 ? 's' : ''}` : '';
    return { error: `${bands} bands${what}${lit} with "${ext.packing}" packing need ${need} attributes, got ${ext.attributes?.length}` };
  }
  const envs = root?.environments;
  if (!Array.isArray(envs) || envs.length === 0) return { error: 'root extension has no environments' };
  if (!Number.isInteger(ext.environment) || !envs[ext.environment]) {
    return { error: `environment ${ext.environment} not in 0..${envs.length - 1}` };
  }
  // Quantized storage (eq. 15): normalized UNSIGNED_SHORT/BYTE accessors, g_k = offset[k] + scale[k]·q_k.
  let quantization = null;
  if (ext.quantization !== undefined) {
    const q = ext.quantization;
    const numbers = (a, min) => Array.isArray(a) && a.length === values && a.every((x) => Number.isFinite(x) && x >= min);
    if (!q || (q.componentType !== 5123 && q.componentType !== 5121)) {
      return { error: `quantization.componentType ${JSON.stringify(q?.componentType)} must be 5123 or 5121` };
    }
    if (!numbers(q.offset, -Infinity) || !numbers(q.scale, 0)) {
      return { error: `quantization needs ${values} finite offsets and ${values} finite scales ≥ 0` };
    }
    quantization = { componentType: q.componentType, offset: q.offset.slice(), scale: q.scale.slice() };
  }
  const accessorIndices = [];
  for (const name of ext.attributes) {
    const index = primitive?.attributes?.[name];
    if (!Number.isInteger(index)) return { error: `attribute ${name} is missing` };
    const acc = accessors?.[index];
    if (!acc) return { error: `attribute ${name}: accessor ${index} missing` };
    if (quantization) {
      if (acc.componentType !== quantization.componentType || acc.normalized !== true || acc.type !== packing.type) {
        return { error: `attribute ${name}: must be a normalized ${packing.type} accessor of componentType ${quantization.componentType}` };
      }
    } else if (acc.componentType !== 5126 || acc.normalized || acc.type !== packing.type) {
      return { error: `attribute ${name}: must be a ${packing.type} FLOAT accessor` };
    }
    accessorIndices.push(index);
  }
  const lights = [];
  for (let k = 0; k < slots.length; k++) {
    const s = slots[k];
    const value = channels * n2 + k;
    const attribute = ext.attributes.indexOf(s?.attribute);
    if (attribute * packing.components + s?.component !== value) {
      return { error: `lights[${k}] must name value ${value}: component ${value % packing.components} of ${ext.attributes[Math.floor(value / packing.components)]} (eq. 10), not ${JSON.stringify(s?.attribute)} component ${s?.component}` };
    }
    const light = envs[s.environment]?.lights?.[s.light];
    if (!light) return { error: `lights[${k}]: environment ${s.environment} has no light ${s.light}` };
    if (light.mode !== 'baked') return { error: `lights[${k}]: light ${s.light} of environment ${s.environment} has mode ${JSON.stringify(light.mode)}, not "baked"` };
    lights.push({ attribute, component: s.component, environment: s.environment, light: s.light });
  }
  const counts = new Set(accessorIndices.map((i) => accessors[i].count));
  if (counts.size !== 1) return { error: 'coefficient attributes have different counts' };
  return {
    plan: {
      bands,
      channels,
      packing: ext.packing,
      components: packing.components,
      attributes: ext.attributes.slice(),
      accessors: accessorIndices,
      environment: ext.environment,
      transfer: ext.transfer,
      quantization,
      lights,
    },
  };
}

/**
 * Per-attribute dequantization uniforms of a quantized plan (eq. 15): `{ scale, offset }`, each
 * an array of `plan.attributes.length` arrays of `plan.components` numbers, component j of
 * element k being value c·k + j (0 past the last value); `null` for FLOAT storage.
 */
export function dequantizationUniforms(plan) {
  const q = plan.quantization;
  if (!q) return null;
  const c = plan.components;
  const pick = (a) => plan.attributes.map((_, k) => Array.from({ length: c }, (_, j) => a[c * k + j] ?? 0));
  return { scale: pick(q.scale), offset: pick(q.offset) };
}

/**
 * Validates an environment object (or a bare `{ bands, coefficients }`, e.g. the output of
 * `shbake env --json`) and returns `{ bands, coefficients }` with numbers copied, or throws.
 */
export function checkEnvironment(env) {
  if (!env || typeof env !== 'object') throw new Error('environment must be an object');
  if (env.basis !== undefined && env.basis !== BASIS) throw new Error(`unsupported basis ${env.basis}`);
  const c = env.coefficients;
  const bands = env.bands ?? Math.round(Math.sqrt(c?.length ?? 0));
  if (!Array.isArray(c) || !Number.isInteger(bands) || bands < 1 || c.length !== bands * bands) {
    throw new Error(`environment needs bands² RGB coefficients (bands ${bands}, got ${c?.length})`);
  }
  const coefficients = c.map((rgb, i) => {
    if (!Array.isArray(rgb) || rgb.length !== 3 || !rgb.every(Number.isFinite)) {
      throw new Error(`coefficient ${i} is not a finite RGB triple`);
    }
    return [rgb[0], rgb[1], rgb[2]];
  });
  if (env.lights === undefined) return { bands, coefficients, lights: [] };
  if (!Array.isArray(env.lights)) throw new Error('lights must be an array');
  const triple = (a) => Array.isArray(a) && a.length === 3 && a.every(Number.isFinite);
  const lights = env.lights.map((l, j) => {
    if (!triple(l?.direction) || !triple(l?.irradiance)) throw new Error(`light ${j} needs a finite direction and irradiance`);
    const len = Math.hypot(...l.direction);
    if (!(len > 0)) throw new Error(`light ${j}: direction is zero`);
    const angularRadius = l.angularRadius ?? 0;
    if (!(Number.isFinite(angularRadius) && angularRadius >= 0)) throw new Error(`light ${j}: angularRadius ${l.angularRadius} is not ≥ 0`);
    return {
      direction: l.direction.map((x) => x / len),
      irradiance: l.irradiance.slice(),
      angularRadius,
      mode: l.mode,
      ...(l.node !== undefined ? { node: l.node } : {}),
    };
  });
  return { bands, coefficients, lights };
}

/**
 * Zonal factor f_l of a uniform disc of angular radius α, normalised to its irradiance E: a disc
 * of radiance E/Ω (Ω = 2π(1 − cos α)) about d has coefficients c_lm = E · f_l · y_lm(d) (README
 * eq. 16 with L = E/Ω), f_l = I_l/(1 − cos α), I_l = ∫_{cos α}^1 P_l(t) dt =
 * (P_{l−1}(cos α) − P_{l+1}(cos α))/(2l + 1), so f_0 = 1 and f_l → 1 as α → 0 (eq. 15).
 */
export function discFactor(l, alpha) {
  const oneMinusCos = 2 * Math.sin(alpha / 2) ** 2;
  if (l === 0 || !(oneMinusCos > 1e-12)) return 1;
  const x = Math.cos(alpha);
  // Legendre P_0 … P_{l+1} at x by the three-term recurrence.
  let p0 = 1, p1 = x;
  const p = [p0, p1];
  for (let k = 1; k <= l; k++) {
    const next = ((2 * k + 1) * x * p1 - k * p0) / (k + 1);
    p0 = p1;
    p1 = next;
    p.push(next);
  }
  return (p[l - 1] - p[l + 1]) / (2 * l + 1) / oneMinusCos;
}

/**
 * Adds a light of the environment (`{ direction, irradiance, angularRadius }`) to RGB
 * coefficients `coeffs` of `bands` bands, in place: a dynamic light (README "Dynamic lights",
 * eq. 15–16) that an engine shows instead of a baked or punctual light it cannot show, e.g. with
 * the environment rotated. The lights plus the residual `coefficients` are the source map, so
 * the sum is the projection of the whole map, the light band-limited like the rest of the sky.
 */
export function addLightToCoefficients(coeffs, bands, light) {
  const [X, Y, Z] = light.direction;
  const y = shEval(bands, X, Y, Z);
  for (let l = 0; l < bands; l++) {
    const f = discFactor(l, light.angularRadius ?? 0);
    for (let m = -l; m <= l; m++) {
      const i = l * (l + 1) + m;
      for (let c = 0; c < 3; c++) coeffs[i][c] += light.irradiance[c] * f * y[i];
    }
  }
  return coeffs;
}

/** The unit quaternion [x, y, z, w] of a row-major 3×3 rotation (Shepperd's method). */
export function matrixToQuaternion(R) {
  const [m00, m01, m02, m10, m11, m12, m20, m21, m22] = R;
  const tr = m00 + m11 + m22;
  let x, y, z, w;
  if (tr > 0) {
    const s = 0.5 / Math.sqrt(tr + 1);
    w = 0.25 / s;
    x = (m21 - m12) * s;
    y = (m02 - m20) * s;
    z = (m10 - m01) * s;
  } else if (m00 > m11 && m00 > m22) {
    const s = 2 * Math.sqrt(1 + m00 - m11 - m22);
    w = (m21 - m12) / s;
    x = 0.25 * s;
    y = (m01 + m10) / s;
    z = (m02 + m20) / s;
  } else if (m11 > m22) {
    const s = 2 * Math.sqrt(1 + m11 - m00 - m22);
    w = (m02 - m20) / s;
    x = (m01 + m10) / s;
    y = 0.25 * s;
    z = (m12 + m21) / s;
  } else {
    const s = 2 * Math.sqrt(1 + m22 - m00 - m11);
    w = (m10 - m01) / s;
    x = (m02 + m20) / s;
    y = (m12 + m21) / s;
    z = 0.25 * s;
  }
  const n = Math.hypot(x, y, z, w);
  return [x / n, y / n, z / n, w / n];
}

/**
 * GLSL ES expression of the vertex radiance for albedo 1 (vec3), with value k of the vertex's
 * transfer read as component k mod c of shTransfer{⌊k/c⌋} (eq. 10, c = `components`):
 * - `channels` 1: Σ_{i<n²} shEnv[i] * g_i (eq. 9), g_i = value i;
 * - `channels` 3: Σ_{i<n²} shEnv[i] * vec3(g_{3i}, g_{3i+1}, g_{3i+2}) (eq. 13: channel c of
 *   coefficient i is value 3i + c, multiplied component-wise with L_i);
 * - plus, for each baked-light slot j of `lights` (a plan's `{ attribute, component }`),
 *   shLights[j] * t_j (eq. 25), t_j that component of shTransfer{attribute}.
 */
export function radianceExpression(bands, components, channels = 1, prefix = 'shTransfer', lights = []) {
  const sw = 'xyzw';
  const value = (k) => `${prefix}${Math.floor(k / components)}.${sw[k % components]}`;
  const terms = [];
  for (let i = 0; i < bands * bands; i++) {
    if (channels === 3) terms.push(`shEnv[${i}] * vec3( ${value(3 * i)}, ${value(3 * i + 1)}, ${value(3 * i + 2)} )`);
    else terms.push(`shEnv[${i}] * ${value(i)}`);
  }
  // Baked lights, eq. (25): + E_j t_j, t_j the value the slot names (the plan's attribute index
  // and component), E_j the uniform shLights[j] (zero while the light is not shown).
  lights.forEach((s, j) => terms.push(`shLights[${j}] * ${prefix}${s.attribute}.${sw[s.component]}`));
  return terms.join(' + ');
}

/** Whether a row-major 3×3 matrix is the identity (no rotation). */
function isIdentity(R) {
  return R.every((v, i) => Math.abs(v - (i % 4 === 0 ? 1 : 0)) < 1e-12);
}

/**
 * The engine-neutral part of the run-time lighting control both integrations return (three.js
 * `gltf.userData.shRadianceTransfer`, Babylon.js `getSHRadianceTransfer`): the asset's
 * environments, an environment shown instead of each primitive's own, a rotation, and the
 * environments' lights (README "Lights"). An engine's control extends it with
 * `toRowMajor3(rotation)` (its rotation types → row-major 3×3), `update()` (uploads
 * {@link SHControl#shownLighting} to its materials and applies {@link SHControl#punctualState}
 * to its lights) and `setEnabled`.
 *
 * Lights: a `"baked"` light shines through its stored transfer (eq. 25) only while its own
 * environment is shown unrotated (the spec's MUST); a `"light"` light is the engine's
 * KHR_lights_punctual light, which an engine registers in {@link SHControl#punctual}: shown with
 * its environment, turned with the rotation, hidden otherwise. A light that cannot be shown that
 * way (a baked light with the environment rotated, a light of an environment the primitive has no
 * slot for, a `"light"` light without an engine light, a light of an environment given as an
 * object) is added to the shown coefficients instead (`foldLights`, default true;
 * {@link addLightToCoefficients}), band-limited like the rest of the sky; with `foldLights: false`
 * it is dropped.
 */
export class SHControl {
  constructor(root, { foldLights = true } = {}) {
    /** The asset's environments (`extensions.EXT_sh_radiance_transfer.environments`), lights checked. */
    this.environments = (root?.environments ?? []).map((e) => ({ ...e, ...checkEnvironment(e) }));
    /** SH-lit meshes (engine-specific records, each with its primitive's `plan`). */
    this.entries = [];
    /** Primitives that could not be lit, with the reason: `{ mesh, primitive, error }`. */
    this.skipped = [];
    /** The engine's KHR_lights_punctual lights of `"light"` lights: `{ environment, light, … }`. */
    this.punctual = [];
    this.foldLights = foldLights;
    this._override = null; // { bands, coefficients, lights } shown instead of each primitive's own
    this._overrideIndex = null; // its index in `environments`, or null for an object
    this._rotation = null; // row-major 3×3, or null for none
    this._enabled = true;
    this._shown = new Map();
  }

  /**
   * Lights every baked primitive with `env`: an index into `environments`, an environment object,
   * or `{ bands, coefficients[, lights] }` (e.g. the JSON printed by `shbake env FILE --json
   * [--lights auto]`); `null` returns each primitive to the environment it names.
   */
  setEnvironment(env) {
    if (env === null || env === undefined) {
      this._override = null;
      this._overrideIndex = null;
    } else if (Number.isInteger(env)) {
      const e = this.environments[env];
      if (!e) throw new RangeError(`environment ${env} not in 0..${this.environments.length - 1}`);
      this._override = e;
      this._overrideIndex = env;
    } else {
      this._override = checkEnvironment(env);
      this._overrideIndex = null;
    }
    this._changed();
  }

  /**
   * Rotates the lighting: the environment is shown as L'(ω) = L(R⁻¹ω), R in glTF axes (the
   * convention of the extension's `rotation` and `shbake --rotate-y`). Accepts what the engine's
   * `toRowMajor3` does, a [x, y, z, w] quaternion or a row-major 3×3 array; `null` resets. Every
   * band is rotated exactly ({@link bandRotation}); `"light"` lights turn with it.
   */
  setRotation(rotation) {
    const R = rotation == null ? null : this.toRowMajor3(rotation);
    this._rotation = R && !isIdentity(R) ? R : null;
    this._changed();
  }

  /** Rotation about glTF +Y by `degrees` (counter-clockwise seen from above), like `--rotate-y`. */
  setRotationY(degrees) {
    this.setRotation(rotationY(degrees));
  }

  /** The current rotation, row-major 3×3 (identity when none). */
  rotation() {
    return this._rotation ? this._rotation.slice() : [1, 0, 0, 0, 1, 0, 0, 0, 1];
  }

  /** Index of the environment a primitive `plan` shows (null for an environment object). */
  shownIndex(plan) {
    return this._override ? this._overrideIndex : plan.environment;
  }

  /** Whether a registered `"light"` light (`{ environment, light }`) is shown: its environment is. */
  punctualShown(p) {
    if (!this._override) return true; // each primitive's own environment: the default, which has the node
    return this._overrideIndex === p.environment;
  }

  /**
   * What a primitive `plan` is lit with now: `coefficients`, the n² RGB coefficients (after
   * override, folded lights and rotation), and `lights`, per baked-light slot of the plan the
   * irradiance E_j to multiply its stored t_j with (eq. 25; [0, 0, 0] while it must not shine).
   */
  shownLighting(plan) {
    const index = this.shownIndex(plan);
    const env = this._override ?? this.environments[plan.environment];
    const slots = plan.lights ?? [];
    const bakedShine = (s) => !this._rotation && index !== null && s.environment === index;
    const lights = slots.map((s) => (bakedShine(s) ? this.environments[s.environment].lights[s.light].irradiance.slice() : [0, 0, 0]));
    // Lights of the shown environment that neither a slot nor an engine light shows.
    const folded = [];
    (env.lights ?? []).forEach((l, j) => {
      if (!this.foldLights) return;
      if (index !== null && slots.some((s) => s.environment === index && s.light === j && bakedShine(s))) return;
      if (index !== null && l.mode === 'light' && this.punctual.some((p) => p.environment === index && p.light === j)) return;
      folded.push(j);
    });
    const key = `${index ?? 'override'}|${folded.join(',')}`;
    let c = this._shown.get(key);
    if (!c) {
      c = env.coefficients;
      if (folded.length) {
        c = c.map((rgb) => rgb.slice());
        for (const j of folded) addLightToCoefficients(c, env.bands, env.lights[j]);
      }
      if (this._rotation) c = rotateCoefficients(c, env.bands, this._rotation);
      this._shown.set(key, c);
    }
    return { coefficients: c, lights };
  }

  /** The coefficients shown for a primitive `plan` ({@link SHControl#shownLighting}). */
  shownCoefficients(plan) {
    return this.shownLighting(plan).coefficients;
  }

  /**
   * For a registered `"light"` light `p`: `{ visible, rotation }`, the rotation (row-major 3×3,
   * glTF axes) to apply to its node on top of the node's own, turning the light with the
   * environment.
   */
  punctualState(p) {
    return { visible: this.punctualShown(p), rotation: this.rotation() };
  }

  _changed() {
    this._shown = new Map();
    this.update();
  }
}
