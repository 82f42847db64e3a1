// Browser tests of the EXT_sh_radiance_transfer engine integrations in spec/EXT_sh_radiance_transfer/:
// the three.js plugin (three/) and the Babylon.js loader extension (babylon/):
//
//   node --test tests/browser/test.mjs        (after `npm ci` in tests/browser; run by tests/browser.rs)
//
// 1. Unit tests of the three.js plugin's pure math (sh.js, framing.js, shared by both engines)
//    against closed forms and the spec's GLSL snippet.
// 2. Bakes samples/scene.gltf with shbake (unshadowed, shadowed, shadowed with "custom" packing,
//    interreflected with an RGB transfer, "channels": 3, quantized u16 and u8), once for both engines,
//    runs the Khronos glTF-Validator on the outputs, renders each with shbake's CPU preview, loads
//    each in headless Chromium (/usr/bin/chromium, SwiftShader WebGL) on each engine's example page
//    (test mode: shbake's preview camera), and compares the pixels: mean |Δ| over the object's
//    pixels (either image non-black) < 2 % of 255. Also checks run-time rotation and environment
//    switching against CPU renders of rotated environments. Every bake under the default sky has
//    its sun as a "baked" light (E·t in the vertex stage, README "Lights"); the "light" mode cases
//    (the sun a KHR_lights_punctual light, shadow-mapped by the engine) have a looser bound, as the
//    engine shadows per pixel where shbake render interpolates a ray-traced value per vertex
//    (LIGHT_MODE below). The Babylon.js cases add RGB transfer
//    in TEXCOORD_0..13, u8 VEC2 storage and a 6-band bake over WebGL 2's attribute limit; the
//    Babylon.js plugin's WGSL is compiled by Chromium's WebGPU (SwiftShader) shader compiler.
//
// Environment: SHBAKE_BIN (the shbake binary; default `cargo run --release --`), CHROMIUM
// (default /usr/bin/chromium), BROWSER_TEST_SAMPLES (shadowed rays per vertex, default 512),
// CI=true (a missing browser or validator fails instead of skipping), UPDATE_SCREENSHOTS=1
// (rewrites the README images in spec/EXT_sh_radiance_transfer/three/ and babylon/).
// Images of each comparison go to target/browser-test/. The browser launch and the page comparison
// are chromium.mjs, shared with tests/pipeline/test.mjs.
import { test, describe, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { existsSync, mkdtempSync, mkdirSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

import { repoRoot } from './serve.mjs';
import { decodePng, compareImages } from './png.mjs';
import { CI, W, H, MEAN_LIMIT, CHROMIUM as chromium, missingPrerequisite, launch, harness, printResults } from './chromium.mjs';
import {
  shEval,
  bandRotation,
  rotateCoefficients,
  rotationY,
  quaternionToMatrix,
  planPrimitive,
  radianceExpression,
  checkEnvironment,
  dequantizationUniforms,
  discFactor,
  addLightToCoefficients,
  matrixToQuaternion,
  SHControl,
} from '../../spec/EXT_sh_radiance_transfer/three/sh.js';
import { framing } from '../../spec/EXT_sh_radiance_transfer/three/framing.js';
import { writeInstancedRow } from './instanced.mjs';

const here = path.dirname(fileURLToPath(import.meta.url));
const pluginDir = path.join(repoRoot, 'spec/EXT_sh_radiance_transfer/three');
/** Visibility rays per vertex for the shadowed bakes (tests/browser.rs lowers it for debug builds). */
const SAMPLES = process.env.BROWSER_TEST_SAMPLES ?? '512';

// ---------------------------------------------------------------------------------------------
// Pure math

/** Deterministic pseudo-random numbers (mulberry32). */
function rng(seed) {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}
function randomDir(r) {
  const y = 2 * r() - 1, a = 2 * Math.PI * r(), s = Math.sqrt(1 - y * y);
  return [s * Math.cos(a), y, s * Math.sin(a)];
}
function randomRotation(r) {
  const q = [r() - 0.5, r() - 0.5, r() - 0.5, r() - 0.5];
  return quaternionToMatrix(q);
}
const apply = (R, [x, y, z]) => [R[0] * x + R[1] * y + R[2] * z, R[3] * x + R[4] * y + R[5] * z, R[6] * x + R[7] * y + R[8] * z];

describe('sh.js', () => {
  test('shEval reproduces the README polynomial table (bands 0–3)', () => {
    const table = ([X, Y, Z]) => [
      0.28209479177387814, -0.4886025119029199 * X, 0.4886025119029199 * Y, -0.4886025119029199 * Z,
      1.0925484305920792 * X * Z, -1.0925484305920792 * X * Y, 0.31539156525252005 * (3 * Y * Y - 1),
      -1.0925484305920792 * Y * Z, 0.5462742152960396 * (Z * Z - X * X),
      -0.5900435899266435 * X * (3 * Z * Z - X * X), 2.890611442640554 * X * Y * Z,
      -0.4570457994644658 * X * (5 * Y * Y - 1), 0.3731763325901154 * Y * (5 * Y * Y - 3),
      -0.4570457994644658 * Z * (5 * Y * Y - 1), 1.445305721320277 * Y * (Z * Z - X * X),
      -0.5900435899266435 * Z * (Z * Z - 3 * X * X),
    ];
    const r = rng(1);
    for (let k = 0; k < 50; k++) {
      const d = randomDir(r);
      const got = shEval(4, ...d), want = table(d);
      for (let i = 0; i < 16; i++) assert.ok(Math.abs(got[i] - want[i]) < 1e-12, `i=${i}: ${got[i]} vs ${want[i]}`);
    }
  });

  test('spec basis-table.json functions match shEval', () => {
    const t = JSON.parse(readFileSync(path.join(repoRoot, 'spec/EXT_sh_radiance_transfer/basis-table.json'), 'utf8'));
    assert.equal(t.functions.length, 16);
    const r = rng(4);
    for (let k = 0; k < 20; k++) {
      const [X, Y, Z] = randomDir(r);
      const got = shEval(4, X, Y, Z);
      for (const f of t.functions) {
        const want = f.normalization * f.terms.reduce((s, [c, px, py, pz]) => s + c * X ** px * Y ** py * Z ** pz, 0);
        assert.ok(Math.abs(got[f.index] - want) < 1e-12, `i=${f.index}: ${got[f.index]} vs ${want}`);
      }
    }
  });

  test('bandRotation: y_i(R d) = Σ_j M_ij y_j(d), M orthogonal (bands 1–4)', () => {
    const r = rng(2);
    let worst = 0;
    for (let trial = 0; trial < 5; trial++) {
      const R = randomRotation(r);
      for (let l = 1; l <= 4; l++) {
        const M = bandRotation(l, R), n = 2 * l + 1, base = l * l;
        for (let k = 0; k < 10; k++) {
          const d = randomDir(r);
          const y = shEval(l + 1, ...d), yr = shEval(l + 1, ...apply(R, d));
          for (let i = 0; i < n; i++) {
            let s = 0;
            for (let j = 0; j < n; j++) s += M[i][j] * y[base + j];
            worst = Math.max(worst, Math.abs(s - yr[base + i]));
          }
        }
        for (let i = 0; i < n; i++) for (let j = 0; j < n; j++) {
          let s = 0;
          for (let k = 0; k < n; k++) s += M[i][k] * M[j][k];
          worst = Math.max(worst, Math.abs(s - (i === j ? 1 : 0)));
        }
      }
    }
    assert.ok(worst < 1e-10, `worst error ${worst}`);
  });

  test('rotateCoefficients: +90° about +Y turns light from +Z into light from +X', () => {
    // A band-1 lobe toward a: L_1,-1 = −c a_X, L_1,0 = c a_Y, L_1,1 = −c a_Z (README table).
    const c = 0.5;
    const coeffs = Array.from({ length: 9 }, () => [0, 0, 0]);
    coeffs[0] = [1, 1, 1];
    coeffs[3] = [-c, -c, -c]; // a = +Z
    const out = rotateCoefficients(coeffs, 3, rotationY(90));
    const close = (a, b) => Math.abs(a - b) < 1e-12;
    assert.ok(close(out[0][0], 1));
    assert.ok(close(out[1][0], -c), `L_1,-1 = ${out[1][0]}`); // a = +X
    assert.ok(close(out[2][0], 0) && close(out[3][0], 0), `${out[2][0]} ${out[3][0]}`);
    // Band 2 of a zonal lobe about +Z: y_2^0 axis turns with it; compare with the lobe about +X.
    const zonal = (a) => {
      const y = shEval(3, ...a);
      return Array.from(y, (v) => [v, v, v]);
    };
    const rotated = rotateCoefficients(zonal([0, 0, 1]), 3, rotationY(90));
    const want = zonal([1, 0, 0]);
    for (let i = 0; i < 9; i++) assert.ok(close(rotated[i][0], want[i][0]), `i=${i}: ${rotated[i][0]} vs ${want[i][0]}`);
  });

  test('radianceExpression follows eq. (10) exactly as the spec GLSL snippet does', () => {
    const glsl = readFileSync(path.join(repoRoot, 'spec/EXT_sh_radiance_transfer/shaders/sh_transfer.glsl'), 'utf8');
    const terms = (fn) => {
      const body = glsl.slice(glsl.indexOf(fn), glsl.indexOf('}', glsl.indexOf(fn)));
      return [...body.matchAll(/env\[(\d+)\] \* (\w)(\d)\.([xyzw])/g)].map((m) => `${m[1]}:${m[3]}.${m[4]}`);
    };
    const ours = (bands, c) => [...radianceExpression(bands, c).matchAll(/shEnv\[(\d+)\] \* shTransfer(\d+)\.([xyzw])/g)].map((m) => `${m[1]}:${m[2]}.${m[3]}`);
    assert.deepEqual(ours(3, 2), terms('vec3 shRadianceTexcoord3('));
    assert.deepEqual(ours(3, 4), terms('vec3 shRadianceCustom3('));
    assert.equal(ours(3, 2).length, 9);
  });

  test('radianceExpression for "channels": 3 matches the spec GLSL RGB snippet (eq. 13)', () => {
    const glsl = readFileSync(path.join(repoRoot, 'spec/EXT_sh_radiance_transfer/shaders/sh_transfer.glsl'), 'utf8');
    const fn = 'vec3 shRadianceCustom3RGB(';
    assert.ok(glsl.includes(fn), `${fn} in sh_transfer.glsl`);
    const body = glsl.slice(glsl.indexOf(fn), glsl.indexOf('}', glsl.indexOf(fn)));
    const theirs = [...body.matchAll(/env\[(\d+)\] \* vec3\(s(\d)\.([xyzw]), s(\d)\.([xyzw]), s(\d)\.([xyzw])\)/g)].map((m) => `${m[1]}:${m[2]}.${m[3]},${m[4]}.${m[5]},${m[6]}.${m[7]}`);
    const ours = [...radianceExpression(3, 4, 3).matchAll(/shEnv\[(\d+)\] \* vec3\( shTransfer(\d+)\.([xyzw]), shTransfer(\d+)\.([xyzw]), shTransfer(\d+)\.([xyzw]) \)/g)].map((m) => `${m[1]}:${m[2]}.${m[3]},${m[4]}.${m[5]},${m[6]}.${m[7]}`);
    assert.equal(theirs.length, 9);
    assert.deepEqual(ours, theirs);
  });

  test('radianceExpression evaluates eq. 9 (mono) and eq. 13 (RGB) on values packed by eq. 10', () => {
    // Evaluates the generated GLSL sum in JavaScript: each term is shEnv[i] * (scalar | vec3(a, b, c)).
    const evaluate = (expr, env, attrs) => {
      const out = [0, 0, 0];
      const read = (s) => s.replace(/shTransfer(\d+)\.([xyzw])/g, (_, k, c) => `${attrs[Number(k)]['xyzw'.indexOf(c)]}`);
      for (const term of expr.split(' + ')) {
        const m = term.match(/^shEnv\[(\d+)\] \* (.*)$/);
        assert.ok(m, `term ${term}`);
        const L = env[Number(m[1])];
        const v = m[2].startsWith('vec3(') ? m[2].slice(5, -1).split(',').map((x) => Number(read(x.trim()))) : Array(3).fill(Number(read(m[2])));
        for (let c = 0; c < 3; c++) out[c] += L[c] * v[c];
      }
      return out;
    };
    const pack = (values, comps) => {
      const attrs = Array.from({ length: Math.ceil(values.length / comps) }, () => new Array(comps).fill(0));
      values.forEach((v, k) => (attrs[Math.floor(k / comps)][k % comps] = v));
      return attrs;
    };
    const r = rng(5);
    for (const bands of [2, 3, 4]) {
      const n2 = bands * bands;
      const env = Array.from({ length: n2 }, () => [r() - 0.3, r() - 0.3, r() - 0.3]);
      for (const comps of [2, 4]) {
        const mono = Array.from({ length: n2 }, () => r() - 0.5);
        const gotMono = evaluate(radianceExpression(bands, comps), env, pack(mono, comps));
        const rgb = Array.from({ length: 3 * n2 }, () => r() - 0.5); // value 3i + c
        const gotRgb = evaluate(radianceExpression(bands, comps, 3), env, pack(rgb, comps));
        for (let c = 0; c < 3; c++) {
          let wantMono = 0, wantRgb = 0;
          for (let i = 0; i < n2; i++) {
            wantMono += env[i][c] * mono[i];
            wantRgb += env[i][c] * rgb[3 * i + c];
          }
          assert.ok(Math.abs(gotMono[c] - wantMono) < 1e-12, `mono bands ${bands} c ${comps}: ${gotMono[c]} vs ${wantMono}`);
          assert.ok(Math.abs(gotRgb[c] - wantRgb) < 1e-12, `RGB bands ${bands} c ${comps} channel ${c}: ${gotRgb[c]} vs ${wantRgb}`);
        }
      }
    }
  });

  test('planPrimitive accepts valid primitives and names what is wrong otherwise', () => {
    const root = { environments: [{ bands: 3, coefficients: Array(9).fill([0, 0, 0]) }] };
    const acc = (type) => ({ componentType: 5126, type, count: 10 });
    const accessors = [acc('VEC3'), acc('VEC2'), acc('VEC2'), acc('VEC2'), acc('VEC2'), acc('VEC2'), acc('VEC4'), acc('VEC4'), acc('VEC4')];
    const tc = ['TEXCOORD_0', 'TEXCOORD_1', 'TEXCOORD_2', 'TEXCOORD_3', 'TEXCOORD_4'];
    const prim = { attributes: { POSITION: 0, TEXCOORD_0: 1, TEXCOORD_1: 2, TEXCOORD_2: 3, TEXCOORD_3: 4, TEXCOORD_4: 5, _SH_TRANSFER_0: 6, _SH_TRANSFER_1: 7, _SH_TRANSFER_2: 8 } };
    const ext = { transfer: 'shadowed', bands: 3, packing: 'texcoord', attributes: tc, environment: 0, samples: 64 };
    const ok = planPrimitive(ext, root, prim, accessors);
    assert.deepEqual(ok.plan.accessors, [1, 2, 3, 4, 5]);
    const custom = planPrimitive({ ...ext, packing: 'custom', attributes: ['_SH_TRANSFER_0', '_SH_TRANSFER_1', '_SH_TRANSFER_2'] }, root, prim, accessors);
    assert.deepEqual(custom.plan.accessors, [6, 7, 8]);
    assert.equal(custom.plan.components, 4);
    assert.match(planPrimitive({ ...ext, attributes: tc.slice(0, 4) }, root, prim, accessors).error, /need 5 attributes/);
    assert.match(planPrimitive({ ...ext, attributes: [...tc.slice(0, 4), 'TEXCOORD_9'] }, root, prim, accessors).error, /TEXCOORD_9 is missing/);
    assert.match(planPrimitive({ ...ext, packing: 'custom', attributes: ['TEXCOORD_0', 'TEXCOORD_1', 'TEXCOORD_2'] }, root, prim, accessors).error, /VEC4 FLOAT/);
    assert.match(planPrimitive({ ...ext, environment: 3 }, root, prim, accessors).error, /environment 3/);
    assert.match(planPrimitive({ ...ext, packing: 'zip' }, root, prim, accessors).error, /unknown packing/);
    // "channels": 3 needs ⌈3n²/c⌉ attributes (27 values: 7 VEC4, 14 VEC2); absent means 1.
    assert.equal(ok.plan.channels, 1);
    const rgbNames = Array.from({ length: 7 }, (_, k) => `_SH_TRANSFER_${k}`);
    const rgbPrim = { attributes: Object.fromEntries([['POSITION', 0], ...rgbNames.map((n) => [n, 6])]) };
    const rgb = planPrimitive({ ...ext, channels: 3, packing: 'custom', attributes: rgbNames }, root, rgbPrim, accessors);
    assert.equal(rgb.error, undefined);
    assert.equal(rgb.plan.channels, 3);
    assert.equal(rgb.plan.attributes.length, 7);
    assert.match(planPrimitive({ ...ext, channels: 3, packing: 'custom', attributes: ['_SH_TRANSFER_0', '_SH_TRANSFER_1', '_SH_TRANSFER_2'] }, root, prim, accessors).error, /3 channels with "custom" packing need 7 attributes, got 3/);
    assert.match(planPrimitive({ ...ext, channels: 3 }, root, prim, accessors).error, /need 14 attributes, got 5/);
    assert.match(planPrimitive({ ...ext, channels: 2 }, root, prim, accessors).error, /channels 2 must be 1 or 3/);
    assert.throws(() => checkEnvironment({ bands: 3, coefficients: [[1, 2, 3]] }), /bands²/);
  });

  test('planPrimitive: quantized primitives (eq. 15) need normalized accessors of the recorded type', () => {
    const root = { environments: [{ bands: 2, coefficients: Array(4).fill([0, 0, 0]) }] };
    const u16 = { componentType: 5123, normalized: true, type: 'VEC2', count: 10 };
    const accessors = [{ componentType: 5126, type: 'VEC3', count: 10 }, u16, u16, { ...u16, normalized: false }, { ...u16, componentType: 5126, normalized: false }];
    const prim = { attributes: { POSITION: 0, TEXCOORD_0: 1, TEXCOORD_1: 2, TEXCOORD_2: 3, TEXCOORD_3: 4 } };
    const quantization = { componentType: 5123, offset: [-1, 0, 0.5, 2], scale: [2, 0, 1, 0.25] };
    const ext = { transfer: 'shadowed', bands: 2, packing: 'texcoord', attributes: ['TEXCOORD_0', 'TEXCOORD_1'], environment: 0, samples: 64, quantization };
    const ok = planPrimitive(ext, root, prim, accessors);
    assert.equal(ok.error, undefined);
    assert.deepEqual(ok.plan.quantization.scale, quantization.scale);
    // Component j of element k is value 2k + j.
    assert.deepEqual(dequantizationUniforms(ok.plan), { scale: [[2, 0], [1, 0.25]], offset: [[-1, 0], [0.5, 2]] });
    assert.equal(dequantizationUniforms(planPrimitive({ ...ext, quantization: undefined }, root, { attributes: { TEXCOORD_0: 4, TEXCOORD_1: 4 } }, accessors).plan), null);
    assert.match(planPrimitive({ ...ext, attributes: ['TEXCOORD_0', 'TEXCOORD_2'] }, root, prim, accessors).error, /TEXCOORD_2: must be a normalized VEC2 accessor of componentType 5123/);
    assert.match(planPrimitive({ ...ext, quantization: { ...quantization, componentType: 5121 } }, root, prim, accessors).error, /componentType 5121/);
    assert.match(planPrimitive({ ...ext, quantization: { ...quantization, componentType: 5126 } }, root, prim, accessors).error, /must be 5123 or 5121/);
    assert.match(planPrimitive({ ...ext, quantization: { ...quantization, scale: [1, 1, 1] } }, root, prim, accessors).error, /4 finite offsets/);
    assert.match(planPrimitive({ ...ext, quantization: { ...quantization, scale: [1, -1, 1, 1] } }, root, prim, accessors).error, /scales ≥ 0/);
    // A FLOAT primitive must not claim quantized accessors, nor the other way round.
    assert.match(planPrimitive({ ...ext, quantization: undefined }, root, prim, accessors).error, /VEC2 FLOAT/);
    // The generated sum reads the dequantized values.
    assert.match(radianceExpression(2, 2, 1, 'shG'), /^shEnv\[0\] \* shG0\.x \+ shEnv\[1\] \* shG0\.y/);
  });

  test('planPrimitive: baked lights (README "Lights") are values channels·n² + k, counted in the attributes and quantization', () => {
    const light = { direction: [0, 1, 0], irradiance: [1, 2, 3], angularRadius: 0.01, mode: 'baked' };
    const root = { environments: [{ bands: 2, coefficients: Array(4).fill([0, 0, 0]), lights: [light, { ...light, mode: 'light', node: 3 }] }] };
    const f2 = { componentType: 5126, type: 'VEC2', count: 10 };
    const accessors = [{ componentType: 5126, type: 'VEC3', count: 10 }, f2, f2, f2];
    const prim = { attributes: { POSITION: 0, TEXCOORD_0: 1, TEXCOORD_1: 2, TEXCOORD_2: 3 } };
    // 2 bands: 4 values + 1 light = 5 values in 3 VEC2 sets; the light is value 4: TEXCOORD_2.x.
    const slot = { attribute: 'TEXCOORD_2', component: 0, environment: 0, light: 0 };
    const ext = { transfer: 'shadowed', bands: 2, packing: 'texcoord', attributes: ['TEXCOORD_0', 'TEXCOORD_1', 'TEXCOORD_2'], environment: 0, samples: 64, lights: [slot] };
    const ok = planPrimitive(ext, root, prim, accessors);
    assert.equal(ok.error, undefined);
    assert.deepEqual(ok.plan.lights, [{ attribute: 2, component: 0, environment: 0, light: 0 }]);
    assert.match(planPrimitive({ ...ext, lights: [] }, root, prim, accessors).error, /need 2 attributes, got 3/);
    assert.match(planPrimitive({ ...ext, attributes: ['TEXCOORD_0', 'TEXCOORD_1'] }, root, prim, accessors).error, /and 1 baked light with "texcoord" packing need 3 attributes, got 2/);
    assert.match(planPrimitive({ ...ext, lights: [{ ...slot, component: 1 }] }, root, prim, accessors).error, /lights\[0\] must name value 4: component 0 of TEXCOORD_2/);
    assert.match(planPrimitive({ ...ext, lights: [{ ...slot, light: 5 }] }, root, prim, accessors).error, /environment 0 has no light 5/);
    assert.match(planPrimitive({ ...ext, lights: [{ ...slot, light: 1 }] }, root, prim, accessors).error, /mode "light", not "baked"/);
    // Quantization holds one offset and scale per value, the light's included.
    const u = { componentType: 5123, normalized: true, type: 'VEC2', count: 10 };
    const q = { componentType: 5123, offset: [0, 0, 0, 0, 0.5], scale: [1, 1, 1, 1, 0.25] };
    const qok = planPrimitive({ ...ext, quantization: q }, root, prim, [accessors[0], u, u, u]);
    assert.equal(qok.error, undefined);
    assert.deepEqual(dequantizationUniforms(qok.plan).scale[2], [0.25, 0]);
    assert.match(planPrimitive({ ...ext, quantization: { ...q, offset: q.offset.slice(0, 4), scale: q.scale.slice(0, 4) } }, root, prim, [accessors[0], u, u, u]).error, /needs 5 finite offsets/);
    assert.throws(() => checkEnvironment({ ...root.environments[0], lights: [{ direction: [0, 0, 0], irradiance: [1, 1, 1] }] }), /direction is zero/);
  });

  test('radianceExpression adds E_j t_j (eq. 25) where the spec GLSL snippet reads the light values', () => {
    const glsl = readFileSync(path.join(repoRoot, 'spec/EXT_sh_radiance_transfer/shaders/sh_transfer.glsl'), 'utf8');
    const lightTerms = (fn) => {
      const body = glsl.slice(glsl.indexOf(fn), glsl.indexOf('}', glsl.indexOf(fn)));
      return [...body.matchAll(/lights\[(\d+)\] \* \w(\d)\.([xyzw])/g)].map((m) => `${m[1]}:${m[2]}.${m[3]}`);
    };
    const ours = (bands, c, channels, n) => {
      const values = channels * bands * bands;
      const slots = Array.from({ length: n }, (_, k) => ({ attribute: Math.floor((values + k) / c), component: (values + k) % c }));
      return [...radianceExpression(bands, c, channels, 'shTransfer', slots).matchAll(/shLights\[(\d+)\] \* shTransfer(\d+)\.([xyzw])/g)].map((m) => `${m[1]}:${m[2]}.${m[3]}`);
    };
    assert.deepEqual(ours(3, 2, 1, 1), lightTerms('vec3 shRadianceTexcoord3('));
    assert.deepEqual(ours(3, 4, 1, 3), lightTerms('vec3 shRadianceCustom3('));
    assert.deepEqual(ours(3, 4, 3, 1), lightTerms('vec3 shRadianceCustom3RGB('));
    assert.deepEqual(ours(3, 2, 1, 1), ['0:4.y']);
  });

  test('discFactor and addLightToCoefficients: a uniform disc of irradiance E projects to E·f_l·y_lm(d) (eq. 16)', () => {
    // f_l against a midpoint rule for ∫_{cos α}^1 P_l(t) dt / (1 − cos α).
    const P = [(t) => 1, (t) => t, (t) => (3 * t * t - 1) / 2, (t) => (5 * t ** 3 - 3 * t) / 2, (t) => (35 * t ** 4 - 30 * t * t + 3) / 8];
    for (const alpha of [0.03, 0.3, 1.2]) {
      const c = Math.cos(alpha), K = 20000;
      for (let l = 0; l < 5; l++) {
        let sum = 0;
        for (let k = 0; k < K; k++) sum += P[l](c + ((k + 0.5) * (1 - c)) / K);
        const want = sum / K;
        assert.ok(Math.abs(discFactor(l, alpha) - want) < 1e-7, `l ${l} α ${alpha}: ${discFactor(l, alpha)} vs ${want}`);
      }
    }
    assert.equal(discFactor(2, 0), 1);
    // Projection of a disc of radiance E/Ω about d, by quadrature over the disc, equals the light added.
    const r = rng(7);
    const d = randomDir(r), alpha = 0.4, E = [2, 1, 0.5];
    const [t1, t2] = (() => {
      const a = Math.abs(d[0]) < 0.9 ? [1, 0, 0] : [0, 1, 0];
      const cross = (u, v) => [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
      const n = (v) => v.map((x) => x / Math.hypot(...v));
      const b1 = n(cross(d, a));
      return [b1, cross(d, b1)];
    })();
    const want = Array.from({ length: 9 }, () => [0, 0, 0]);
    const Omega = 2 * Math.PI * (1 - Math.cos(alpha));
    const NT = 400, NP = 400;
    for (let i = 0; i < NT; i++) {
      const ct = 1 - ((i + 0.5) / NT) * (1 - Math.cos(alpha)), st = Math.sqrt(1 - ct * ct);
      for (let j = 0; j < NP; j++) {
        const ph = (2 * Math.PI * (j + 0.5)) / NP;
        const w = [0, 1, 2].map((k) => ct * d[k] + st * (Math.cos(ph) * t1[k] + Math.sin(ph) * t2[k]));
        const y = shEval(3, ...w);
        const dw = Omega / (NT * NP);
        for (let q = 0; q < 9; q++) for (let ch = 0; ch < 3; ch++) want[q][ch] += (E[ch] / Omega) * y[q] * dw;
      }
    }
    const got = addLightToCoefficients(Array.from({ length: 9 }, () => [0, 0, 0]), 3, { direction: d, irradiance: E, angularRadius: alpha });
    for (let q = 0; q < 9; q++) for (let ch = 0; ch < 3; ch++) assert.ok(Math.abs(got[q][ch] - want[q][ch]) < 1e-5, `i ${q}: ${got[q][ch]} vs ${want[q][ch]}`);
  });

  test('matrixToQuaternion inverts quaternionToMatrix', () => {
    const r = rng(8);
    for (let k = 0; k < 200; k++) {
      const R = randomRotation(r);
      const back = quaternionToMatrix(matrixToQuaternion(R));
      for (let i = 0; i < 9; i++) assert.ok(Math.abs(back[i] - R[i]) < 1e-12, `${R} vs ${back}`);
    }
  });

  test('SHControl: baked lights shine only in their own environment, unrotated; the others are folded into L_i or dropped', () => {
    const light = (x, E, mode = 'baked') => ({ direction: [x, Math.sqrt(1 - x * x), 0], irradiance: [E, E, E], angularRadius: 0.02, mode });
    const coeffs = (v) => Array.from({ length: 9 }, (_, i) => [v + i, v - i, v * i]);
    const root = { environments: [
      { bands: 3, coefficients: coeffs(1), lights: [light(0.6, 4)] },
      { bands: 3, coefficients: coeffs(2), lights: [light(-0.3, 7)] },
      { bands: 3, coefficients: coeffs(3), lights: [light(0.1, 5, 'light')] },
    ] };
    // A primitive with a slot for the lights of environments 0 and 1 (shbake bakes one per light).
    const plan = { environment: 0, lights: [{ environment: 0, light: 0 }, { environment: 1, light: 0 }] };
    const c = new (class extends SHControl { toRowMajor3(r) { return r.length === 4 ? quaternionToMatrix(r) : r; } update() {} })(root);
    const folded = (e, lights) => lights.reduce((a, l) => addLightToCoefficients(a, 3, l), root.environments[e].coefficients.map((x) => x.slice()));
    const close = (a, b) => a.every((x, i) => x.every((v, ch) => Math.abs(v - b[i][ch]) < 1e-9));
    let s = c.shownLighting(plan);
    assert.deepEqual(s.lights, [[4, 4, 4], [0, 0, 0]]);
    assert.deepEqual(s.coefficients, root.environments[0].coefficients);
    c.setEnvironment(1);
    s = c.shownLighting(plan);
    assert.deepEqual(s.lights, [[0, 0, 0], [7, 7, 7]]);
    assert.deepEqual(s.coefficients, root.environments[1].coefficients);
    // Rotated: no baked light shines; the shown environment's light is in the rotated L_i.
    c.setRotationY(40);
    s = c.shownLighting(plan);
    assert.deepEqual(s.lights, [[0, 0, 0], [0, 0, 0]]);
    assert.ok(close(s.coefficients, rotateCoefficients(folded(1, root.environments[1].lights), 3, rotationY(40))));
    c.setRotationY(0);
    assert.deepEqual(c.shownLighting(plan).lights, [[0, 0, 0], [7, 7, 7]]);
    // A "light" light without an engine light, and an environment object's lights, are folded.
    c.setEnvironment(2);
    s = c.shownLighting(plan);
    assert.deepEqual(s.lights, [[0, 0, 0], [0, 0, 0]]);
    assert.ok(close(s.coefficients, folded(2, root.environments[2].lights)));
    c.punctual.push({ environment: 2, light: 0 });
    assert.deepEqual(c.shownLighting(plan).coefficients, root.environments[2].coefficients);
    assert.equal(c.punctualShown(c.punctual[0]), true);
    c.setEnvironment(0);
    assert.equal(c.punctualShown(c.punctual[0]), false);
    c.setEnvironment({ bands: 3, coefficients: coeffs(5), lights: [light(0.2, 3)] });
    s = c.shownLighting(plan);
    assert.deepEqual(s.lights, [[0, 0, 0], [0, 0, 0]]);
    assert.ok(close(s.coefficients, addLightToCoefficients(coeffs(5), 3, checkEnvironment({ bands: 3, coefficients: coeffs(5), lights: [light(0.2, 3)] }).lights[0])));
    assert.equal(c.punctualShown(c.punctual[0]), false);
    // foldLights: false drops what cannot shine.
    const d = new (class extends SHControl { toRowMajor3(r) { return r; } update() {} })(root, { foldLights: false });
    d.setRotationY(40);
    s = d.shownLighting(plan);
    assert.deepEqual(s.lights, [[0, 0, 0], [0, 0, 0]]);
    assert.ok(close(s.coefficients, rotateCoefficients(root.environments[0].coefficients, 3, rotationY(40))));
  });

  test('framing: every box corner inside the 1/1.05 margin, one on it (camera.rs closed form)', () => {
    const r = rng(3);
    for (let k = 0; k < 20; k++) {
      const lo = [r() * 4 - 2, r() * 4 - 2, r() * 4 - 2];
      const hi = lo.map((v) => v + 0.1 + 3 * r());
      const aspect = 0.5 + 1.5 * r();
      const f = framing(lo, hi, aspect);
      // Camera frame as three.js lookAt builds it.
      const zc = [f.eye[0] - f.target[0], f.eye[1] - f.target[1], f.eye[2] - f.target[2]];
      const zl = Math.hypot(...zc), z = zc.map((v) => v / zl);
      const xr = [z[2], 0, -z[0]], xl = Math.hypot(...xr), x = xr.map((v) => v / xl);
      const y = [z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]];
      const t = Math.tan((f.fov * Math.PI) / 360);
      let edge = 0;
      for (let c = 0; c < 8; c++) {
        const p = [c & 1 ? hi[0] : lo[0], c & 2 ? hi[1] : lo[1], c & 4 ? hi[2] : lo[2]];
        const d = p.map((v, i) => v - f.eye[i]);
        const cz = -(d[0] * z[0] + d[1] * z[1] + d[2] * z[2]);
        assert.ok(cz > f.near && cz < f.far, `corner depth ${cz} outside [${f.near}, ${f.far}]`);
        const nx = (d[0] * x[0] + d[1] * x[1] + d[2] * x[2]) / (cz * t * Math.fround(aspect));
        const ny = (d[0] * y[0] + d[1] * y[1] + d[2] * y[2]) / (cz * t);
        edge = Math.max(edge, Math.abs(nx), Math.abs(ny));
      }
      assert.ok(Math.abs(edge - 1 / 1.05) < 1e-5, `largest |ndc| ${edge}, want ${1 / 1.05}`);
      // 35° azimuth from +Z toward +X, 25° elevation.
      assert.ok(Math.abs(Math.atan2(z[0], z[2]) - (35 * Math.PI) / 180) < 1e-6);
      assert.ok(Math.abs(Math.asin(z[1]) - (25 * Math.PI) / 180) < 1e-6);
    }
  });
});

// ---------------------------------------------------------------------------------------------
// Headless Chromium vs shbake's CPU preview

const skipReason = missingPrerequisite();
if (skipReason) {
  if (CI) {
    test('browser prerequisites (CI=true: required)', () => assert.fail(skipReason));
  } else {
    console.log(`skipping the browser tests: ${skipReason}`);
  }
}

function shbake(args) {
  const bin = process.env.SHBAKE_BIN;
  const [cmd, full] = bin ? [bin, args] : ['cargo', ['run', '--release', '--quiet', '--', ...args]];
  return execFileSync(cmd, full, { cwd: repoRoot, encoding: 'utf8', stdio: ['ignore', 'pipe', 'pipe'], maxBuffer: 64 << 20 });
}

/** The JSON chunk of a .glb file. */
function glbJson(file) {
  const b = readFileSync(file);
  assert.equal(b.readUInt32LE(0), 0x46546c67, `${file}: not a glb`);
  const len = b.readUInt32LE(12);
  assert.equal(b.readUInt32LE(16), 0x4e4f534a, `${file}: first chunk is not JSON`);
  return JSON.parse(b.subarray(20, 20 + len).toString('utf8'));
}

function validate(file) {
  const dir = path.join(repoRoot, 'tests/validator');
  if (!existsSync(path.join(dir, 'node_modules/gltf-validator'))) {
    if (CI) assert.fail('tests/validator/node_modules missing (npm ci in tests/validator)');
    console.log('skipping glTF-Validator: run `npm ci` in tests/validator');
    return null;
  }
  let out;
  try {
    out = execFileSync(process.execPath, [path.join(dir, 'validate.mjs'), file], { encoding: 'utf8', maxBuffer: 64 << 20 });
  } catch (e) {
    out = e.stdout;
  }
  const report = JSON.parse(out);
  const bad = report.issues.messages.filter((m) => m.severity === 0 || (m.severity === 1 && m.code !== 'UNSUPPORTED_EXTENSION'));
  assert.equal(bad.length, 0, `${file}: ${bad.map((m) => `${m.code} ${m.pointer}: ${m.message}`).join('\n')}`);
  return report.issues;
}

/**
 * The bound of a "light" mode comparison: the engine shades the sun per pixel with its shadow
 * map, `shbake render` per vertex with the ray-traced disc transfer (src/transfer/sun.rs) and
 * Gouraud interpolation, so the two differ along shadow edges and terminators (measured at
 * 480×360: mean |Δ| 0.37–0.63 %, 0.7–1.1 % of the object pixels off by > 64/255). A sun without
 * shadows fails both bounds (1.49 %, 3.3 %), so the bound sees the shadows.
 */
const LIGHT_MODE = { limit: 0.01, over64: 0.015 };

/** What the interreflected view must differ from the shadowed one by: 10× an engine–CPU difference. */
const BOUNCE_MIN = 0.003;

/** The JSON of a .glb or .gltf in the shared folder. */
const assetJson = (tmp, file) => (file.endsWith('.glb') ? glbJson(path.join(tmp, file)) : JSON.parse(readFileSync(path.join(tmp, file), 'utf8')));

/**
 * The environment-light cases of one engine's page (README "Lights"): `"light"` mode against
 * `shbake render` with {@link LIGHT_MODE}'s bound, turned with the sky and hidden under another
 * environment; `"baked"` lights dropped while they must not shine.
 */
function lightCases(state, { open, shot, check }) {
  const evaluate = (fn, arg) => state.page.evaluate(fn, arg);
  const sunOf = (file) => assetJson(state.tmp, file).extensions.EXT_sh_radiance_transfer.environments[0].lights[0];

  test('"light" mode: the sun is a KHR_lights_punctual light with a shadow map, within the light-mode bound', async (t) => {
    const json = assetJson(state.tmp, 'scene_l.glb');
    const sun = sunOf('scene_l.glb');
    assert.equal(sun.mode, 'light');
    assert.deepEqual(json.nodes[sun.node].extensions.KHR_lights_punctual, { light: 0 });
    assert.equal(json.extensions.KHR_lights_punctual.lights[0].type, 'directional');
    for (const p of json.meshes.flatMap((m) => m.primitives)) assert.equal(p.extensions.EXT_sh_radiance_transfer.lights, undefined);
    const info = await open('scene_l.glb');
    assert.deepEqual([info.lights, info.shadows], [1, true]);
    check(t, 'light-mode', await shot(), 'cpu_l.png', LIGHT_MODE);
    // The control: the sun without its shadows fails the bound.
    await open('scene_l.glb', '&shadows=0');
    const c = compareImages(await shot(), decodePng(readFileSync(path.join(state.tmp, 'cpu_l.png'))));
    t.diagnostic(`without shadows: mean |Δ| ${(100 * c.mean).toFixed(3)} %, ${c.over64} of ${c.maskPixels} px off by > 64/255`);
    assert.ok(c.mean > LIGHT_MODE.limit && c.over64 > LIGHT_MODE.over64 * c.maskPixels, 'a sun without shadows must fail the light-mode bound');
  });

  test('"light" mode: setRotationY(90) turns the sun with the sky, as a bake under the turned sky', async (t) => {
    await open('scene_l.glb');
    await evaluate(() => window.shbake.setRotationY(90));
    const [p] = await evaluate(() => window.shbake.punctual());
    const want = sunOf('scene_l90.glb').direction;
    assert.ok(p.visible && p.direction.every((x, i) => Math.abs(x - want[i]) < 1e-6), `sun towards ${p.direction}, want ${want}`);
    check(t, 'light-mode-rot90', await shot(), 'cpu_l90.png', LIGHT_MODE);
    await evaluate(() => window.shbake.setRotationY(-90));
    check(t, 'light-mode-rot-90-vs-rot90', await shot(), 'cpu_l90.png', { ...LIGHT_MODE, expectDifferent: true });
  });

  test('"light" mode: showing another environment hides the sun (`render --env …`)', async (t) => {
    await open('scene_l.glb');
    const env = JSON.parse(readFileSync(path.join(state.tmp, 'env_m60.json'), 'utf8'));
    await evaluate((e) => window.shbake.setEnvironment(e), env);
    assert.equal((await evaluate(() => window.shbake.punctual()))[0].visible, false);
    check(t, 'light-mode-env-switch', await shot(), 'cpu_l_env_m60.png');
    await evaluate(() => window.shbake.setEnvironment(null));
    assert.equal((await evaluate(() => window.shbake.punctual()))[0].visible, true);
    check(t, 'light-mode-env-back', await shot(), 'cpu_l.png', LIGHT_MODE);
  });

  test('"baked" lights: E·t only while their environment is shown unrotated (foldLights: false drops them)', async (t) => {
    const sun = sunOf('scene_hdr.glb');
    assert.equal(sun.mode, 'baked');
    await open('scene_hdr.glb', '&foldLights=0');
    // three.js keeps the uniforms in doubles, Babylon.js in a Float32Array.
    const shown = await evaluate(() => window.shbake.shownLights());
    assert.equal(shown.length, 4);
    for (const [e] of shown) assert.ok(e.every((x, c) => Math.abs(x - sun.irradiance[c]) <= 1e-6 * sun.irradiance[c]), `${e} vs ${sun.irradiance}`);
    check(t, 'baked-unfolded', await shot(), 'cpu_hdr.png');
    await evaluate(() => window.shbake.setRotationY(90));
    assert.deepEqual(await evaluate(() => window.shbake.shownLights()), Array(4).fill([[0, 0, 0]]));
    // Without the sun the rotated view is far from the whole map's (which the default folds in).
    check(t, 'baked-dropped-rot90', await shot(), 'cpu_hdr_rot90.png', { expectDifferent: true });
    await evaluate(() => window.shbake.setRotationY(0));
    check(t, 'baked-unrotated-again', await shot(), 'cpu_hdr.png');
    // Another environment (the unshadowed transfer is scene_u's): the sun is dropped, and the
    // environment given (the whole map, no lights of its own) is shown.
    const env = JSON.parse(readFileSync(path.join(state.tmp, 'env_m60.json'), 'utf8'));
    await evaluate((e) => window.shbake.setEnvironment(e), env);
    assert.deepEqual(await evaluate(() => window.shbake.shownLights()), Array(4).fill([[0, 0, 0]]));
    check(t, 'baked-env-switch', await shot(), 'cpu_u_env_m60.png');
  });
}

// Shared by the three.js and the Babylon.js cases: one set of bakes and CPU renders, one server
// and one browser.
let shared = null;
const artifacts = path.join(repoRoot, 'target/browser-test');

function setup() {
  shared ??= prepare();
  return shared;
}

async function prepare() {
  const tmp = mkdtempSync(path.join(os.tmpdir(), 'shbake-browser-'));
  mkdirSync(artifacts, { recursive: true });
  const bake = (name, ...extra) => shbake(['bake', 'samples/scene.gltf', '-o', path.join(tmp, name), ...extra]);
  bake('scene_u.glb', '--transfer', 'unshadowed');
  bake('scene_s.glb', '--transfer', 'shadowed', '--samples', SAMPLES);
  bake('scene_c.glb', '--transfer', 'shadowed', '--samples', SAMPLES, '--pack', 'custom');
  bake('scene_g.gltf', '--transfer', 'unshadowed');
  bake('scene_hdr.glb', '--transfer', 'unshadowed', '--env', 'samples/default_env.hdr');
  bake('scene_ir.glb', '--transfer', 'interreflected', '--samples', SAMPLES, '--pack', 'custom');
  bake('scene_s16.glb', '--transfer', 'shadowed', '--samples', SAMPLES, '--quantize', 'u16');
  bake('scene_c8.glb', '--transfer', 'shadowed', '--samples', SAMPLES, '--pack', 'custom', '--quantize', 'u8');
  // Babylon.js only: RGB with "texcoord" packing (TEXCOORD_0..13, past Babylon's TEXCOORD_0..5),
  // u8 VEC2 (byteStride 4), and 6 bands (18 VEC2 sets, more than WebGL 2's 16 attributes).
  bake('scene_irt.glb', '--transfer', 'interreflected', '--samples', SAMPLES);
  bake('scene_s8.glb', '--transfer', 'shadowed', '--samples', SAMPLES, '--quantize', 'u8');
  bake('scene_b6.glb', '--transfer', 'unshadowed', '--bands', '6');
  // "light" mode: the default sky's sun as a KHR_lights_punctual light; and the same bake with
  // the sky turned by 90°, the reference for turning the first at run time.
  bake('scene_l.glb', '--transfer', 'shadowed', '--samples', SAMPLES, '--lights-mode', 'light');
  bake('scene_l90.glb', '--transfer', 'shadowed', '--samples', SAMPLES, '--lights-mode', 'light', '--rotate-y', '90');
  // EXT_mesh_gpu_instancing: instance groups (unshadowed: the turned box alone; shadowed: each box).
  const row = writeInstancedRow(tmp);
  shbake(['bake', row, '-o', path.join(tmp, 'row_u.glb'), '--transfer', 'unshadowed']);
  shbake(['bake', row, '-o', path.join(tmp, 'row_s.glb'), '--samples', SAMPLES, '--tolerance', '0']);
  const render = (file, out, ...extra) => shbake(['render', path.join(tmp, file), '-o', path.join(tmp, out), '--width', `${W}`, '--height', `${H}`, ...extra]);
  render('row_u.glb', 'cpu_row_u.png');
  render('row_s.glb', 'cpu_row_s.png');
  render('scene_u.glb', 'cpu_u.png');
  render('scene_s.glb', 'cpu_s.png');
  render('scene_c.glb', 'cpu_c.png');
  render('scene_hdr.glb', 'cpu_hdr.png');
  render('scene_ir.glb', 'cpu_ir.png');
  render('scene_s16.glb', 'cpu_s16.png');
  render('scene_c8.glb', 'cpu_c8.png');
  render('scene_irt.glb', 'cpu_irt.png');
  render('scene_s8.glb', 'cpu_s8.png');
  render('scene_b6.glb', 'cpu_b6.png');
  render('scene_l.glb', 'cpu_l.png');
  render('scene_l90.glb', 'cpu_l90.png');
  render('scene_l.glb', 'cpu_l_env_m60.png', '--env', 'samples/default_env.hdr', '--rotate-y', '-60');
  render('scene_hdr.glb', 'cpu_hdr_rot90.png', '--env', 'samples/default_env.hdr', '--rotate-y', '90');
  render('scene_u.glb', 'cpu_u_env_m60.png', '--env', 'samples/default_env.hdr', '--rotate-y', '-60');
  writeFileSync(path.join(tmp, 'env_m60.json'), shbake(['env', 'samples/default_env.hdr', '--rotate-y', '-60', '--json']));

  return launch(tmp);
}

after(async () => {
  const s = await shared?.catch(() => null);
  if (!s) return;
  await s.close();
  rmSync(s.tmp, { recursive: true, force: true });
});

describe('three.js plugin in headless Chromium', { skip: skipReason }, () => {
  let tmp, url, page;
  const results = [];
  const state = {};
  const { open, shot, check } = harness('three', state, results, artifacts);

  before(async () => {
    Object.assign(state, await setup());
    ({ tmp, url, page } = state);
  });

  after(() => printResults('three.js case', results));

  test('validator accepts the baked files', () => {
    for (const f of ['scene_u.glb', 'scene_s.glb', 'scene_c.glb', 'scene_hdr.glb', 'scene_ir.glb', 'scene_s16.glb', 'scene_c8.glb', 'row_u.glb', 'row_s.glb', 'scene_l.glb']) validate(path.join(tmp, f));
  });

  test('every bake under a sky with a sun stores it as a baked light after the coefficients (eq. 10)', () => {
    // value channels·n² + 0: TEXCOORD_4.y (9 values in VEC2), _SH_TRANSFER_2.y (VEC4), _SH_TRANSFER_6.w (RGB, 27 values).
    for (const [file, attribute, component] of [['scene_s.glb', 'TEXCOORD_4', 1], ['scene_c8.glb', '_SH_TRANSFER_2', 1], ['scene_ir.glb', '_SH_TRANSFER_6', 3], ['scene_hdr.glb', 'TEXCOORD_4', 1]]) {
      const json = glbJson(path.join(tmp, file));
      assert.equal(json.extensions.EXT_sh_radiance_transfer.environments[0].lights[0].mode, 'baked', file);
      for (const p of json.meshes.flatMap((m) => m.primitives)) {
        assert.deepEqual(p.extensions.EXT_sh_radiance_transfer.lights, [{ attribute, component, environment: 0, light: 0 }], file);
      }
    }
  });

  lightCases(state, { open, shot, check });

  test('interreflected, RGB transfer ("channels": 3), custom packing (_SH_TRANSFER_0..6)', async (t) => {
    const json = glbJson(path.join(tmp, 'scene_ir.glb'));
    const exts = json.meshes.flatMap((m) => m.primitives.map((p) => p.extensions?.EXT_sh_radiance_transfer)).filter(Boolean);
    assert.equal(exts.length, 4);
    for (const e of exts) {
      assert.equal(e.transfer, 'interreflected');
      assert.equal(e.channels, 3, 'samples/scene.gltf has coloured base colours');
      assert.ok(Number.isInteger(e.bounces) && e.bounces >= 1, `bounces ${e.bounces}`);
    }
    const { bound } = await open('scene_ir.glb');
    const names = Array.from({ length: 7 }, (_, k) => `_sh_transfer_${k}`);
    for (const b of bound) assert.deepEqual(b.map((x) => x.threeName), names);
    const img = await shot();
    check(t, 'interreflected-rgb', img, 'cpu_ir.png');
    // The bounced light shows: the same view without interreflection must not pass (the bounces
    // add 0.65 % of full scale on average over the object, 20× the plugin–CPU difference; the
    // sun, a baked light, is direct only, README "Lights").
    check(t, 'interreflected-vs-shadowed', img, 'cpu_c.png', { expectDifferent: BOUNCE_MIN });
  });

  test('unshadowed, texcoord packing (TEXCOORD_0..4 = uv, uv1, uv2, uv3, texcoord_4)', async (t) => {
    const { bound } = await open('scene_u.glb');
    // GLTFLoader's names (ATTRIBUTES table, then lower-cased), found by accessor identity.
    for (const b of bound) {
      assert.deepEqual(b.map((x) => x.threeName), ['uv', 'uv1', 'uv2', 'uv3', 'texcoord_4']);
      for (const x of b) assert.equal(x.threeName, x.expected);
    }
    check(t, 'unshadowed', await shot(), 'cpu_u.png');
  });

  test('shadowed, texcoord packing', async (t) => {
    await open('scene_s.glb');
    check(t, 'shadowed', await shot(), 'cpu_s.png');
  });

  test('EXT_mesh_gpu_instancing: every instance group is SH-lit and renders like the CPU preview', async (t) => {
    for (const [file, groups] of [['row_u.glb', 2], ['row_s.glb', 4]]) {
      const nodes = glbJson(path.join(state.tmp, file)).nodes.filter((n) => n.extensions?.EXT_mesh_gpu_instancing);
      assert.equal(nodes.length, groups, `${file}: instance groups`);
      // The floor and one primitive per group.
      await open(file, '', { primitives: 1 + groups });
      check(t, `instanced-${file.slice(4, 5)}`, await shot(), `cpu_${file.replace('.glb', '.png')}`, { coverage: 0.1 });
    }
  });

  test('shadowed, custom packing (_SH_TRANSFER_0..2)', async (t) => {
    const { bound } = await open('scene_c.glb');
    for (const b of bound) assert.deepEqual(b.map((x) => x.threeName), ['_sh_transfer_0', '_sh_transfer_1', '_sh_transfer_2']);
    check(t, 'shadowed-custom', await shot(), 'cpu_c.png');
  });

  test('quantized u16 (texcoord) and u8 (custom) render like the f32 bake (eq. 15 in the shader)', async (t) => {
    for (const [file, type] of [['scene_s16.glb', 5123], ['scene_c8.glb', 5121]]) {
      const json = glbJson(path.join(tmp, file));
      const prims = json.meshes.flatMap((m) => m.primitives).filter((p) => p.extensions?.EXT_sh_radiance_transfer);
      assert.equal(prims.length, 4);
      for (const p of prims) {
        const e = p.extensions.EXT_sh_radiance_transfer;
        assert.equal(e.quantization?.componentType, type, `${file}: quantization record`);
        for (const a of e.attributes) {
          const acc = json.accessors[p.attributes[a]];
          assert.equal(acc.componentType, type);
          assert.equal(acc.normalized, true);
        }
      }
    }
    await open('scene_s.glb');
    const f32 = await shot();
    await open('scene_s16.glb');
    const u16 = await shot();
    // Against shbake's CPU preview of the same quantized file, and against the f32 bake in the
    // browser: u16 rounding (≤ scale/131070 per coefficient) is far below one 8-bit step.
    check(t, 'shadowed-u16', u16, 'cpu_s16.png');
    const d = compareImages(u16, f32);
    const msg = `u16 vs f32 in the browser: mean |Δ| ${(100 * d.mean).toFixed(4)} %, max ${(100 * d.max).toFixed(1)} %, ${d.over2} of ${d.maskPixels} px off by > 2/255`;
    t.diagnostic(msg);
    assert.ok(d.maskPixels > 0.2 * W * H, msg);
    assert.ok(d.mean < 0.002 && d.over2 <= 0.001 * d.maskPixels, msg);
    await open('scene_c8.glb');
    const u8 = await shot();
    check(t, 'shadowed-custom-u8', u8, 'cpu_c8.png');
  });

  test('run-time rotation: setRotationY(90) matches `render --env … --rotate-y 90`', async (t) => {
    await open('scene_hdr.glb');
    const before = await shot();
    check(t, 'hdr', before, 'cpu_hdr.png');
    check(t, 'hdr-unrotated-vs-rot90', before, 'cpu_hdr_rot90.png', { expectDifferent: true });
    await page.evaluate(() => window.shbake.setRotationY(90));
    check(t, 'rotated-90', await shot(), 'cpu_hdr_rot90.png');
    // The opposite sense of rotation must not pass.
    await page.evaluate(() => window.shbake.setRotationY(-90));
    check(t, 'rotated-minus-90-vs-rot90', await shot(), 'cpu_hdr_rot90.png', { expectDifferent: true });
    // Via the URL parameter too.
    await open('scene_hdr.glb', '&rotateY=90');
    check(t, 'rotated-90-url', await shot(), 'cpu_hdr_rot90.png');
  });

  test('environment switching: setEnvironment(shbake env --json) matches `render --env …`', async (t) => {
    await open('scene_u.glb');
    const env = JSON.parse(readFileSync(path.join(tmp, 'env_m60.json'), 'utf8'));
    await page.evaluate((e) => window.shbake.setEnvironment(e), env);
    check(t, 'env-switch', await shot(), 'cpu_u_env_m60.png');
    await page.evaluate(() => window.shbake.setEnvironment(0));
    check(t, 'env-switch-back', await shot(), 'cpu_u.png');
  });

  test('a primitive whose extension names a missing attribute keeps its own material', async () => {
    const gltf = JSON.parse(readFileSync(path.join(tmp, 'scene_g.gltf'), 'utf8'));
    gltf.meshes[1].primitives[0].extensions.EXT_sh_radiance_transfer.attributes[4] = 'TEXCOORD_9';
    writeFileSync(path.join(tmp, 'scene_bad.gltf'), JSON.stringify(gltf));
    await open('scene_bad.gltf', '', { primitives: 3, skipped: [/mesh 1 primitive 0: attribute TEXCOORD_9 is missing/] });
    // The sphere still renders (with its standard material, unlit here), the rest SH-lit.
    const img = await shot();
    assert.ok(compareImages(img, decodePng(readFileSync(path.join(tmp, 'cpu_u.png')))).maskPixels > 0.2 * W * H);
  });

  test('README images', { skip: process.env.UPDATE_SCREENSHOTS !== '1' && 'set UPDATE_SCREENSHOTS=1 to rewrite them' }, async () => {
    writeFileSync(path.join(pluginDir, 'cpu-preview.png'), readFileSync(path.join(tmp, 'cpu_s.png')));
    await page.setViewportSize({ width: 2 * W, height: H });
    await page.goto(`${url}/spec/EXT_sh_radiance_transfer/three/example.html?model=/data/scene_s.glb`);
    await page.waitForFunction(() => window.shbakeReady || window.shbakeError, null, { timeout: 60000 });
    await page.waitForTimeout(500);
    writeFileSync(path.join(pluginDir, 'example.png'), await page.screenshot({ type: 'png' }));
    await page.setViewportSize({ width: W, height: H });
  });
});

// ---------------------------------------------------------------------------------------------
// Babylon.js loader extension (spec/EXT_sh_radiance_transfer/babylon) in headless Chromium

const babylonDir = path.join(repoRoot, 'spec/EXT_sh_radiance_transfer/babylon');
const haveBabylon = existsSync(path.join(here, 'node_modules/@babylonjs/core')) && existsSync(path.join(here, 'node_modules/@babylonjs/loaders'));
const babylonSkip = skipReason || (!haveBabylon && 'tests/browser/node_modules/@babylonjs missing (npm ci in tests/browser)');
if (!skipReason && !haveBabylon && CI) test('Babylon.js packages (CI=true: required)', () => assert.fail(babylonSkip));

/**
 * A standalone WGSL module around the Babylon plugin's injected WGSL (shader.js `shaderCode`), with
 * Babylon's declarations turned into plain WGSL the way Babylon's WGSL processor does it:
 * `attribute x: T;` → a VertexInputs member, `varying` → a FragmentInputs member, uniforms →
 * one uniform struct read as `uniforms.x`.
 */
function babylonWgslModule(shader, shaderCode) {
  const vs = shaderCode(shader, 'vertex', 'WGSL'), fs = shaderCode(shader, 'fragment', 'WGSL');
  const attrs = [...vs.CUSTOM_VERTEX_DEFINITIONS.matchAll(/^attribute (\w+): (\w+);$/gm)].map((m, k) => `@location(${k}) ${m[1]}: ${m[2]},`);
  assert.equal(attrs.length, shader.attributes, 'one attribute declaration per coefficient attribute');
  assert.match(vs.CUSTOM_VERTEX_DEFINITIONS, /^varying vSHRadiance: vec3f;$/m);
  assert.equal(fs.CUSTOM_FRAGMENT_DEFINITIONS, 'varying vSHRadiance: vec3f;');
  const n2 = shader.bands * shader.bands, K = shader.attributes, L = shader.lights?.length ?? 0;
  const q = shader.quantized ? `shScale: array<vec4f, ${K}>,\n  shOffset: array<vec4f, ${K}>,` : '';
  const lights = L ? `shLights: array<vec3f, ${L}>,` : '';
  return `struct Uniforms {
  shEnv: array<vec3f, ${n2}>,
  ${lights}
  ${q}
};
@group(0) @binding(0) var<uniform> uniforms: Uniforms;
struct VertexInputs {
  ${attrs.join('\n  ')}
};
struct FragmentInputs {
  @builtin(position) position: vec4f,
  @location(0) vSHRadiance: vec3f,
};
@vertex fn vs_main(vertexInputs: VertexInputs) -> FragmentInputs {
  var vertexOutputs: FragmentInputs;
  vertexOutputs.position = vec4f(0.0, 0.0, 0.0, 1.0);
${vs.CUSTOM_VERTEX_MAIN_END}
  return vertexOutputs;
}
@fragment fn fs_main(fragmentInputs: FragmentInputs) -> @location(0) vec4f {
  var surfaceAlbedo: vec3f = vec3f(0.5);
  ${fs.CUSTOM_FRAGMENT_BEFORE_LIGHTS}
  surfaceAlbedo = vec3f(0.25);
  let finalEmissive: vec3f = vec3f(0.0);
  var diffuseBase: vec3f = vec3f(0.125);
  var finalColor: vec4f = vec4f(surfaceAlbedo, 1.0);
  ${fs.CUSTOM_FRAGMENT_BEFORE_FOG}
  return finalColor;
}
`;
}

describe('Babylon.js material plugin WGSL compiles with Chromium\'s WebGPU shader compiler', { skip: babylonSkip }, () => {
  test('every packing, channel count and storage; a broken module is refused', async (t) => {
    const { shaderCode } = await import('../../spec/EXT_sh_radiance_transfer/babylon/shader.js');
    const variants = [
      { bands: 3, components: 2, channels: 1, attributes: 5, quantized: false },
      { bands: 3, components: 4, channels: 1, attributes: 3, quantized: true },
      { bands: 3, components: 4, channels: 3, attributes: 7, quantized: false },
      { bands: 3, components: 2, channels: 3, attributes: 14, quantized: true },
      { bands: 4, components: 4, channels: 1, attributes: 4, quantized: false, clampNegative: false },
      { bands: 2, components: 2, channels: 1, attributes: 2, quantized: true },
      // Baked lights (the 3-band spare components) and "light" mode's direct diffuse.
      { bands: 3, components: 2, channels: 1, attributes: 5, quantized: true, lights: [{ attribute: 4, component: 1 }] },
      { bands: 3, components: 4, channels: 1, attributes: 3, quantized: false, lights: [{ attribute: 2, component: 1 }, { attribute: 2, component: 2 }], directLights: true },
    ];
    const modules = variants.map((v) => babylonWgslModule(v, shaderCode));
    // The control: a module that must not compile (a vec2f coefficient attribute read as a vec4f).
    modules.push(modules[0].replace('shG0: vec2f', 'shG0: vec4f'));
    const { url } = await setup();
    const { chromium: pw } = await import('playwright-core');
    // WebGPU needs the GPU process (no --disable-gpu); SwiftShader provides the adapter.
    const browser = await pw.launch({
      executablePath: chromium,
      headless: true,
      args: ['--headless', '--no-sandbox', '--enable-unsafe-webgpu', '--use-webgpu-adapter=swiftshader', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
    });
    try {
      const page = await browser.newPage();
      // Any page of the (secure, localhost) origin: WebGPU is only exposed to secure contexts.
      await page.goto(`${url}/spec/EXT_sh_radiance_transfer/babylon/shader.js`);
      const out = await page.evaluate(async (sources) => {
        const adapter = await navigator.gpu?.requestAdapter();
        if (!adapter) return { error: 'no WebGPU adapter' };
        const device = await adapter.requestDevice();
        const results = [];
        for (const code of sources) {
          device.pushErrorScope('validation');
          const module = device.createShaderModule({ code });
          const info = await module.getCompilationInfo();
          const scope = await device.popErrorScope();
          results.push(info.messages.filter((m) => m.type === 'error').map((m) => `${m.lineNum}:${m.linePos} ${m.message}`).concat(scope ? [scope.message] : []));
        }
        return { adapter: adapter.info?.description || adapter.info?.vendor || 'adapter', results };
      }, modules);
      assert.equal(out.error, undefined, out.error);
      t.diagnostic(`WebGPU adapter: ${out.adapter}`);
      variants.forEach((v, i) => assert.deepEqual(out.results[i], [], `${JSON.stringify(v)}:\n${out.results[i].join('\n')}\n${modules[i]}`));
      assert.ok(out.results.at(-1).length > 0, 'the broken control module must not compile');
    } finally {
      await browser.close();
    }
  });
});

describe('Babylon.js loader extension in headless Chromium (WebGL 2, GLSL)', { skip: babylonSkip }, () => {
  const results = [];
  const state = {};
  const { open, shot, check } = harness('babylon', state, results, artifacts);

  before(async () => Object.assign(state, await setup()));
  after(() => printResults('Babylon.js case', results));

  /** The glTF attribute names each SH-lit mesh's shTransferK buffers came from, and their storage. */
  const names = (info) => info.bound.map((b) => b.map((x) => x.gltfName));

  test('validator accepts the Babylon-only bakes', () => {
    for (const f of ['scene_irt.glb', 'scene_s8.glb', 'scene_b6.glb']) validate(path.join(state.tmp, f));
  });

  lightCases(state, { open, shot, check });

  test('unshadowed, texcoord packing (TEXCOORD_0..4 read as shTransfer0..4)', async (t) => {
    const info = await open('scene_u.glb');
    assert.equal(info.shaderLanguage, 'GLSL');
    for (const b of info.bound) {
      assert.deepEqual(b.map((x) => x.gltfName), ['TEXCOORD_0', 'TEXCOORD_1', 'TEXCOORD_2', 'TEXCOORD_3', 'TEXCOORD_4']);
      for (const x of b) assert.deepEqual([x.size, x.type, x.normalized], [2, 5126, false]);
    }
    check(t, 'unshadowed', await shot(), 'cpu_u.png');
  });

  test('EXT_mesh_gpu_instancing: every instance group is SH-lit and renders like the CPU preview', async (t) => {
    for (const [file, groups] of [['row_u.glb', 2], ['row_s.glb', 4]]) {
      const nodes = glbJson(path.join(state.tmp, file)).nodes.filter((n) => n.extensions?.EXT_mesh_gpu_instancing);
      assert.equal(nodes.length, groups, `${file}: instance groups`);
      // The floor and one primitive per group.
      await open(file, '', { primitives: 1 + groups });
      check(t, `instanced-${file.slice(4, 5)}`, await shot(), `cpu_${file.replace('.glb', '.png')}`, { coverage: 0.1 });
    }
  });

  test('shadowed, texcoord packing', async (t) => {
    await open('scene_s.glb');
    check(t, 'shadowed', await shot(), 'cpu_s.png');
  });

  test('shadowed, custom packing (_SH_TRANSFER_0..2, which Babylon\'s loader drops)', async (t) => {
    const info = await open('scene_c.glb');
    for (const b of info.bound) {
      assert.deepEqual(b.map((x) => x.gltfName), ['_SH_TRANSFER_0', '_SH_TRANSFER_1', '_SH_TRANSFER_2']);
      for (const x of b) assert.equal(x.size, 4);
    }
    check(t, 'shadowed-custom', await shot(), 'cpu_c.png');
  });

  test('interreflected RGB ("channels": 3), custom packing and texcoord packing past TEXCOORD_5', async (t) => {
    const info = await open('scene_ir.glb');
    for (const n of names(info)) assert.deepEqual(n, Array.from({ length: 7 }, (_, k) => `_SH_TRANSFER_${k}`));
    const img = await shot();
    check(t, 'interreflected-rgb', img, 'cpu_ir.png');
    // The bounced light shows: the shadowed view must not pass (README of three/: 0.65 %).
    check(t, 'interreflected-vs-shadowed', img, 'cpu_c.png', { expectDifferent: BOUNCE_MIN });
    // 27 values in 14 VEC2 sets: with POSITION and NORMAL exactly WebGL 2's 16 attributes.
    const json = glbJson(path.join(state.tmp, 'scene_irt.glb'));
    for (const p of json.meshes.flatMap((m) => m.primitives)) assert.equal(p.extensions.EXT_sh_radiance_transfer.channels, 3);
    const infoT = await open('scene_irt.glb');
    for (const n of names(infoT)) assert.deepEqual(n, Array.from({ length: 14 }, (_, k) => `TEXCOORD_${k}`));
    check(t, 'interreflected-rgb-texcoord', await shot(), 'cpu_irt.png');
  });

  test('quantized u16 (texcoord), u8 (texcoord, byteStride 4) and u8 (custom): eq. 15 in the shader', async (t) => {
    for (const [file, type, cpu, name] of [
      ['scene_s16.glb', 5123, 'cpu_s16.png', 'shadowed-u16'],
      ['scene_s8.glb', 5121, 'cpu_s8.png', 'shadowed-u8'],
      ['scene_c8.glb', 5121, 'cpu_c8.png', 'shadowed-custom-u8'],
    ]) {
      const json = glbJson(path.join(state.tmp, file));
      for (const p of json.meshes.flatMap((m) => m.primitives)) assert.equal(p.extensions.EXT_sh_radiance_transfer.quantization?.componentType, type, file);
      const info = await open(file);
      // The loader keeps the integers normalized (the shader sees q in [0, 1]).
      for (const b of info.bound) for (const x of b) assert.deepEqual([x.type, x.normalized], [type, true], `${file}: ${JSON.stringify(x)}`);
      check(t, name, await shot(), cpu);
    }
  });

  test('6 bands and the sun in 19 VEC2 sets: warns at load time and shades the first 5 bands, the sun in their L_i', async (t) => {
    // Unshadowed transfer has no band 5 (Â_5 = 0, README eq. 7), so the 5-band prefix is exact;
    // the sun's value (the 19th set) is not bound, so the sun is shown band-limited in the
    // coefficients instead of as E·t (measured 0.24 % from the CPU preview's E·t).
    const info = await open('scene_b6.glb', '', {
      reduced: Array(4).fill(/primitive 0: 19 coefficient attributes \("texcoord" packing.*shading the first 5 of 6 bands; bake with --pack custom \(10 attributes\)/),
    });
    assert.deepEqual(info.bands, [5, 5, 5, 5]);
    assert.deepEqual(await state.page.evaluate(() => window.shbake.shownLights()), [[], [], [], []]);
    check(t, '6-bands-prefix', await shot(), 'cpu_b6.png');
  });

  test('run-time rotation: setRotationY(90) matches `render --env … --rotate-y 90`', async (t) => {
    await open('scene_hdr.glb');
    const before = await shot();
    check(t, 'hdr', before, 'cpu_hdr.png');
    await state.page.evaluate(() => window.shbake.setRotationY(90));
    check(t, 'rotated-90', await shot(), 'cpu_hdr_rot90.png');
    await state.page.evaluate(() => window.shbake.setRotationY(-90));
    check(t, 'rotated-minus-90-vs-rot90', await shot(), 'cpu_hdr_rot90.png', { expectDifferent: true });
    await open('scene_hdr.glb', '&rotateY=90');
    check(t, 'rotated-90-url', await shot(), 'cpu_hdr_rot90.png');
  });

  test('environment switching: setEnvironment(shbake env --json) matches `render --env …`', async (t) => {
    await open('scene_u.glb');
    const env = JSON.parse(readFileSync(path.join(state.tmp, 'env_m60.json'), 'utf8'));
    await state.page.evaluate((e) => window.shbake.setEnvironment(e), env);
    check(t, 'env-switch', await shot(), 'cpu_u_env_m60.png');
    await state.page.evaluate(() => window.shbake.setEnvironment(0));
    check(t, 'env-switch-back', await shot(), 'cpu_u.png');
  });

  test('a primitive whose extension names a missing attribute keeps its material, with a warning', async () => {
    const gltf = JSON.parse(readFileSync(path.join(state.tmp, 'scene_g.gltf'), 'utf8'));
    gltf.meshes[1].primitives[0].extensions.EXT_sh_radiance_transfer.attributes[4] = 'TEXCOORD_9';
    writeFileSync(path.join(state.tmp, 'scene_bad.gltf'), JSON.stringify(gltf));
    await open('scene_bad.gltf', '', { primitives: 3, skipped: [/mesh 1 \(sphere\) primitive 0: attribute TEXCOORD_9 is missing/] });
  });

  test('README image', { skip: process.env.UPDATE_SCREENSHOTS !== '1' && 'set UPDATE_SCREENSHOTS=1 to rewrite it' }, async () => {
    const { page, url } = state;
    await page.setViewportSize({ width: 2 * W, height: H });
    await page.goto(`${url}/spec/EXT_sh_radiance_transfer/babylon/example.html?model=/data/scene_s.glb`);
    await page.waitForFunction(() => window.shbakeReady || window.shbakeError, null, { timeout: 60000 });
    assert.equal(await page.evaluate(() => window.shbakeError), undefined);
    await page.waitForTimeout(500);
    writeFileSync(path.join(babylonDir, 'example.png'), await page.screenshot({ type: 'png' }));
    await page.setViewportSize({ width: W, height: H });
  });
});
