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
  const need = Math.ceil((channels * n2) / packing.components);
  if (!Array.isArray(ext.attributes) || ext.attributes.length !== need) {
    const what = channels === 3 ? ` and 3 channels` : '';
    return { error: `${bands} bands${what} with "${ext.packing}" packing need ${need} attributes, got ${ext.attributes?.length}` };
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
    const values = channels * n2;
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
  return { bands, coefficients };
}

/**
 * GLSL ES expression of the vertex radiance for albedo 1 (vec3), with value k of the vertex's
 * transfer read as component k mod c of shTransfer{⌊k/c⌋} (eq. 10, c = `components`):
 * - `channels` 1: Σ_{i<n²} shEnv[i] * g_i (eq. 9), g_i = value i;
 * - `channels` 3: Σ_{i<n²} shEnv[i] * vec3(g_{3i}, g_{3i+1}, g_{3i+2}) (eq. 13: channel c of
 *   coefficient i is value 3i + c, multiplied component-wise with L_i).
 */
export function radianceExpression(bands, components, channels = 1, prefix = 'shTransfer') {
  const sw = 'xyzw';
  const value = (k) => `${prefix}${Math.floor(k / components)}.${sw[k % components]}`;
  const terms = [];
  for (let i = 0; i < bands * bands; i++) {
    if (channels === 3) terms.push(`shEnv[${i}] * vec3( ${value(3 * i)}, ${value(3 * i + 1)}, ${value(3 * i + 2)} )`);
    else terms.push(`shEnv[${i}] * ${value(i)}`);
  }
  return terms.join(' + ');
}

/**
 * The engine-neutral part of the run-time lighting control both integrations return (three.js
 * `gltf.userData.shRadianceTransfer`, Babylon.js `getSHRadianceTransfer`): the asset's
 * environments, an environment shown instead of each primitive's own, and a rotation. An engine's
 * control extends it with `toRowMajor3(rotation)` (its rotation types → row-major 3×3),
 * `update()` (uploads {@link SHControl#shownCoefficients} to its materials) and `setEnabled`.
 */
export class SHControl {
  constructor(root) {
    /** The asset's environments (`extensions.EXT_sh_radiance_transfer.environments`). */
    this.environments = (root?.environments ?? []).map((e) => ({ ...e, ...checkEnvironment(e) }));
    /** SH-lit meshes (engine-specific records, each with its primitive's `plan`). */
    this.entries = [];
    /** Primitives that could not be lit, with the reason: `{ mesh, primitive, error }`. */
    this.skipped = [];
    this._override = null; // { bands, coefficients } shown instead of each primitive's own
    this._rotation = null; // row-major 3×3, or null for none
    this._enabled = true;
    this._shown = new Map();
  }

  /**
   * Lights every baked primitive with `env`: an index into `environments`, an environment object,
   * or `{ bands, coefficients }` (e.g. the JSON printed by `shbake env FILE --json`); `null`
   * returns each primitive to the environment it names.
   */
  setEnvironment(env) {
    if (env === null || env === undefined) this._override = null;
    else if (Number.isInteger(env)) {
      const e = this.environments[env];
      if (!e) throw new RangeError(`environment ${env} not in 0..${this.environments.length - 1}`);
      this._override = e;
    } else this._override = checkEnvironment(env);
    this._changed();
  }

  /**
   * Rotates the lighting: the environment is shown as L'(ω) = L(R⁻¹ω), R in glTF axes (the
   * convention of the extension's `rotation` and `shbake --rotate-y`). Accepts what the engine's
   * `toRowMajor3` does, a [x, y, z, w] quaternion or a row-major 3×3 array; `null` resets. Every
   * band is rotated exactly ({@link bandRotation}).
   */
  setRotation(rotation) {
    this._rotation = rotation == null ? null : this.toRowMajor3(rotation);
    this._changed();
  }

  /** Rotation about glTF +Y by `degrees` (counter-clockwise seen from above), like `--rotate-y`. */
  setRotationY(degrees) {
    this.setRotation(rotationY(degrees));
  }

  /** The coefficients shown for a primitive `plan` (after override and rotation). */
  shownCoefficients(plan) {
    const env = this._override ?? this.environments[plan.environment];
    const key = this._override ? 'override' : plan.environment;
    let c = this._shown.get(key);
    if (!c) {
      c = this._rotation ? rotateCoefficients(env.coefficients, env.bands, this._rotation) : env.coefficients;
      this._shown.set(key, c);
    }
    return c;
  }

  _changed() {
    this._shown = new Map();
    this.update();
  }
}

