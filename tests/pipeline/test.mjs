// The bake through the asset pipeline: glTF-Transform (CLI and scripts) with the
// EXT_sh_radiance_transfer extension of spec/EXT_sh_radiance_transfer/gltf-transform, and gltfpack.
//
//   node --test tests/pipeline/test.mjs        (after `npm ci` in tests/pipeline; run by tests/pipeline.rs)
//
// 1. Bakes corpus assets with shbake (DamagedHelmet: textured, one primitive; ShapeCollection: seven
//    mesh nodes that join into one primitive; CesiumMilkTruck: nested, animated, instanced wheels;
//    DamagedHelmet again with custom packing and u16 quantization).
// 2. Runs each glTF-Transform CLI step on them with `--config …/config.mjs` and checks the output:
//    the extension and every primitive object survive with names the spec allows, no anonymous or
//    private coefficient set is left, every vertex carries the coefficients of an input vertex at
//    the same world position and normal (and, for steps that drop no vertex, every input vertex is
//    still there), and `shbake inspect` reads it.
// 3. The pictures (helmet): `shbake render` of each step output that moves no vertex (copy, dedup,
//    weld, reorder, prune, resample) is its input's render, pixel for pixel; and the three.js plugin
//    in headless Chromium (tests/browser/chromium.mjs, one browser) draws the weld, dedup, optimize,
//    simplify and quantize outputs as `shbake render` does (mean |Δ| over the object < 2 % of 255,
//    with the textures taken off, which the CPU preview does not sample).
// 4. gltfpack: before the bake it is fine (the output bakes); after the bake it drops the extension
//    whatever the flags. glTF-Transform before the bake: decompressed Draco and meshopt assets, and
//    an optimized (welded, simplified) one, bake.
// 5. The extension from a script (io.registerExtensions): transforms by function, the warnings and
//    removals when a transfer cannot be kept, and malformed input.
//
// Environment: SHBAKE_BIN (the shbake binary; default `cargo run --release --`), PIPELINE_OUT (a
// folder to keep the outputs in and a manifest.json listing them, which tests/pipeline.rs runs the
// Khronos glTF-Validator on; default a temporary folder), CHROMIUM (default /usr/bin/chromium),
// CI=true (a missing corpus, browser or tests/browser/node_modules fails instead of skipping).
// Images of each browser comparison go to target/pipeline-test/.
import { test, describe, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { execFile as execFileCb } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync, readFileSync, writeFileSync } from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { promisify } from 'node:util';

import { NodeIO, Logger } from '@gltf-transform/core';
import { ALL_EXTENSIONS } from '@gltf-transform/extensions';
import { weld, unweld, join, prune, flatten, dedup, resample, simplify, reorder, quantize } from '@gltf-transform/functions';
import { MeshoptDecoder, MeshoptEncoder, MeshoptSimplifier } from 'meshoptimizer';
import draco3d from 'draco3dgltf';

import { readGltf, bakedVertices, matchVertices, accessor, nodeWorlds } from './gltf.mjs';
import { EXTSHRadianceTransfer } from '../../spec/EXT_sh_radiance_transfer/gltf-transform/index.mjs';
import { W, H, MEAN_LIMIT, missingPrerequisite, launch, harness, printResults } from '../browser/chromium.mjs';
import { decodePng, compareImages } from '../browser/png.mjs';

const execFile = promisify(execFileCb);
const here = path.dirname(fileURLToPath(import.meta.url));
const repoRoot = path.resolve(here, '../..');
const EXT = 'EXT_sh_radiance_transfer';
// The rule of tests/common/mod.rs `ci()`: CI set, not empty, not "false" or "0".
const CI = !!process.env.CI && !['false', '0'].includes(process.env.CI);
const CORPUS = path.resolve(repoRoot, '../shared/corpus/models');
const CONFIG = path.join(repoRoot, 'spec/EXT_sh_radiance_transfer/gltf-transform/config.mjs');
const CLI = path.join(here, 'node_modules/@gltf-transform/cli/bin/cli.js');
const GLTFPACK = path.join(here, 'node_modules/gltfpack/cli.js');
const OUT = process.env.PIPELINE_OUT || mkdtempSync(path.join(os.tmpdir(), 'shbake-pipeline-'));
mkdirSync(OUT, { recursive: true });
/** Rays per vertex: the checks compare the coefficients as baked, not their accuracy. */
const SAMPLES = '64';

/** Files for tests/pipeline.rs: { file, reference, primitives }; written at the end. */
const manifest = [];
process.on('exit', () => writeFileSync(path.join(OUT, 'manifest.json'), JSON.stringify(manifest, null, 2) + '\n'));

async function run(cmd, args) {
  try {
    return await execFile(cmd, args, { maxBuffer: 64 << 20 });
  } catch (e) {
    throw new Error(`${[cmd, ...args].join(' ')} failed (${e.code}):\n${e.stdout}\n${e.stderr}`);
  }
}

function shbake(...args) {
  return process.env.SHBAKE_BIN
    ? run(process.env.SHBAKE_BIN, args)
    : run('cargo', ['run', '--quiet', '--release', '--manifest-path', path.join(repoRoot, 'Cargo.toml'), '--', ...args]);
}

function corpusFile(rel) {
  const p = path.join(CORPUS, rel);
  if (existsSync(p)) return p;
  if (CI) throw new Error(`CI must not skip: corpus file ${p} is missing`);
  return null;
}

// ---------------------------------------------------------------------------------------------
// Baked inputs

const ASSETS = {
  helmet: { src: 'DamagedHelmet/glTF-Binary/DamagedHelmet.glb', args: [] },
  'helmet-custom-u16': { src: 'DamagedHelmet/glTF-Binary/DamagedHelmet.glb', args: ['--pack', 'custom', '--quantize', 'u16'] },
  shapes: { src: 'gltf-transform/ShapeCollection.glb', args: [] },
  truck: { src: 'CesiumMilkTruck/glTF/CesiumMilkTruck.gltf', args: [] },
  // The sun as a KHR_lights_punctual light on a new root node, which join and optimize renumber.
  'shapes-light': { src: 'gltf-transform/ShapeCollection.glb', args: ['--lights-mode', 'light'] },
};

/** name → baked file (null when the corpus is absent). */
const baked = {};
async function bake(name) {
  if (name in baked) return baked[name];
  const { src, args } = ASSETS[name];
  const input = corpusFile(src);
  if (!input) return (baked[name] = null);
  const out = path.join(OUT, `${name}.glb`);
  await shbake('bake', input, '--samples', SAMPLES, ...args, '-o', out);
  manifest.push({ file: out, reference: input, primitives: countPrimitives(readGltf(out).json) });
  return (baked[name] = out);
}

function countPrimitives(json) {
  return (json.meshes || []).flatMap((m) => m.primitives).filter((p) => p.extensions?.[EXT]).length;
}

// ---------------------------------------------------------------------------------------------
// The steps

/**
 * args: the CLI command; fn: the same transforms by function (for the assets run from a script;
 * none: the CLI only). vertices: how the count of baked world-space vertices may change. cover:
 * every input vertex must still be found in the output. tol: max |Δg| allowed.
 */
const STEPS = {
  copy: { args: ['copy'], fn: () => [], vertices: 'same' },
  dedup: { args: ['dedup'], fn: () => [dedup()], vertices: 'same' },
  weld: { args: ['weld'], fn: () => [weld()], vertices: 'fewer-or-same' },
  unweld: { args: ['unweld'], fn: () => [unweld()], vertices: 'more' },
  resample: { args: ['resample'], fn: () => [resample()], vertices: 'same' },
  prune: { args: ['prune'], fn: () => [prune()], vertices: 'same' },
  join: { args: ['join'], fn: () => [join()], vertices: 'same' },
  // Fewer vertices on the helmet (asserted below); the shapes' flat-shaded seams lock every vertex.
  simplify: {
    args: ['simplify', '--ratio', '0.5', '--error', '0.01'],
    fn: () => [weld(), simplify({ simplifier: MeshoptSimplifier, ratio: 0.5, error: 0.01 })],
    vertices: 'fewer-or-same',
    cover: false,
  },
  reorder: { args: ['reorder', '--target', 'size'], fn: () => [reorder({ encoder: MeshoptEncoder, target: 'size' })], vertices: 'same' },
  optimize: { args: ['optimize', '--compress', 'false', '--texture-compress', 'false'], vertices: 'fewer-or-same', cover: false },
  // quantize's default 12 bits for custom attributes over [-1, 1] (one step 1/2047; its bit
  // replication adds up to about half a step), plus the extension's u16 re-expression
  // (≤ scale/131070).
  quantize: { args: ['quantize'], fn: () => [quantize()], vertices: 'same', tol: 1 / 2047 + 2 / 131070, lossy: true },
  // Geometry only: the coefficients' in-memory names left out of the pattern stay FLOAT.
  'quantize-geometry': {
    args: ['quantize', '--pattern', '!_SHRT_*'],
    fn: () => [quantize({ pattern: /^(?!_SHRT_)/ })],
    vertices: 'same',
    lossy: true,
    float: true,
  },
};

/**
 * asset → [steps, how]. Every step runs through the CLI on the helmet; the other assets run the
 * same transforms by function in this process (a CLI start costs about a second), optimize (a
 * CLI composite) through the CLI.
 */
const PLAN = {
  helmet: [Object.keys(STEPS), 'cli'],
  shapes: [Object.keys(STEPS).filter((s) => s !== 'quantize-geometry'), 'script'],
  // Custom names and shbake's own u16 storage (which quantize re-rounds to its 12 bits in place).
  'helmet-custom-u16': [['copy', 'weld', 'prune', 'quantize', 'optimize'], 'script'],
  // Nested and animated nodes, and instanced wheels that shbake gave a mesh each.
  truck: [['resample', 'optimize', 'quantize'], 'script'],
  // A light's node, renumbered when the seven shape nodes become one.
  'shapes-light': [['copy', 'join', 'prune', 'optimize'], 'script'],
};

/**
 * Output primitive objects compared with the input's, besides `attributes`, `quantization` and
 * the baked lights' `attribute` (checked against the packing rule instead).
 */
function stripDef(def) {
  const d = structuredClone(def);
  delete d.attributes;
  delete d.quantization;
  for (const l of d.lights ?? []) delete l.attribute;
  return d;
}

/**
 * The root object with each light's `node` replaced by the KHR_lights_punctual light it holds,
 * and the directions (world +Z) of those nodes by light, `"environment/light"` → [x, y, z].
 */
function rootWithLights(doc) {
  const root = structuredClone(doc.json.extensions[EXT]);
  const worlds = nodeWorlds(doc);
  const towards = {};
  root.environments.forEach((e, ei) => {
    (e.lights ?? []).forEach((l, j) => {
      if (l.node === undefined) return;
      const m = worlds.get(l.node);
      if (m) {
        const len = Math.hypot(m[8], m[9], m[10]);
        towards[`${ei}/${j}`] = [m[8] / len, m[9] / len, m[10] / len];
      }
      const index = doc.json.nodes[l.node]?.extensions?.KHR_lights_punctual?.light;
      l.node = doc.json.extensions?.KHR_lights_punctual?.lights?.[index] ?? `node ${l.node} holds no KHR_lights_punctual light`;
    });
  });
  return { root, towards };
}

/**
 * Checks an output of a step against its baked input; returns a one-line summary.
 */
async function checkOutput(inputFile, outputFile, stepName, step) {
  const input = readGltf(inputFile);
  const output = readGltf(outputFile);
  const ij = input.json;
  const oj = output.json;
  assert.ok(oj.extensionsUsed?.includes(EXT), `${stepName}: ${EXT} missing from extensionsUsed`);
  assert.ok(!oj.extensionsRequired?.includes(EXT), `${stepName}: ${EXT} must not be required`);
  // The root object is the input's, but for the lights' node indices: each must still point at
  // the node with the input's KHR_lights_punctual light, turned towards the light.
  const [ri, ro] = [rootWithLights(input), rootWithLights(output)];
  assert.deepEqual(ro.root, ri.root, `${stepName}: the root object changed`);
  assert.deepEqual(Object.keys(ro.towards), Object.keys(ri.towards), `${stepName}: light nodes`);
  for (const [key, z] of Object.entries(ro.towards)) {
    const [e, j] = key.split('/').map(Number);
    const d = ij.extensions[EXT].environments[e].lights[j].direction;
    assert.ok(z.every((x, i) => Math.abs(x - d[i]) < 1e-6), `${stepName}: light ${key}'s node points to ${z}, the light is towards ${d}`);
  }

  const inputPrims = ij.meshes.flatMap((m) => m.primitives);
  const template = stripDef(inputPrims.find((p) => p.extensions?.[EXT]).extensions[EXT]);
  const inputQuantized = inputPrims.some((p) => p.extensions?.[EXT]?.quantization);
  // Attribute names of the input that are not coefficient sets.
  const own = new Set(inputPrims.flatMap((p) => Object.keys(p.attributes).filter((a) => !p.extensions?.[EXT]?.attributes.includes(a))));
  let primitives = 0;
  oj.meshes.forEach((mesh, mi) => {
    mesh.primitives.forEach((prim, pi) => {
      const where = `${stepName}: /meshes/${mi}/primitives/${pi}`;
      const def = prim.extensions?.[EXT];
      const names = Object.keys(prim.attributes);
      assert.ok(!names.some((n) => n.startsWith('_SHRT')), `${where}: private attribute names written: ${names}`);
      if (!def) {
        assert.ok(prim.mode !== undefined && prim.mode !== 4, `${where}: a triangle primitive lost its transfer`);
        return;
      }
      primitives++;
      assert.deepEqual(stripDef(def), template, `${where}: the primitive object changed`);
      // Each baked light names value channels·n² + k of the packing rule (spec eq. 10).
      const c = def.packing === 'texcoord' ? 2 : 4;
      (def.lights ?? []).forEach((l, k) => {
        const v = (def.channels ?? 1) * def.bands * def.bands + k;
        assert.deepEqual([l.attribute, l.component], [def.attributes[Math.floor(v / c)], v % c], `${where}: lights[${k}]`);
      });
      if (def.quantization) assert.ok(inputQuantized || (step.lossy && !step.float), `${where}: quantized by a step that keeps coefficients as they are`);
      const extra = names.filter((n) => !def.attributes.includes(n) && !own.has(n));
      assert.deepEqual(extra, [], `${where}: attributes that are neither the input's own nor listed coefficient sets`);
      if (def.packing === 'texcoord') {
        const ownSets = names.filter((n) => /^TEXCOORD_\d+$/.test(n) && !def.attributes.includes(n)).length;
        assert.deepEqual(def.attributes, def.attributes.map((_, k) => `TEXCOORD_${ownSets + k}`), `${where}: coefficient sets must follow the primitive's own TEXCOORD sets`);
      } else {
        assert.deepEqual(def.attributes, inputPrims.find((p) => p.extensions?.[EXT]).extensions[EXT].attributes, `${where}: custom names changed`);
      }
      const vertices = oj.accessors[prim.attributes.POSITION].count;
      for (const name of def.attributes) {
        const acc = oj.accessors[prim.attributes[name]];
        const want = def.quantization ? def.quantization.componentType : 5126;
        assert.equal(acc.componentType, want, `${where}: ${name} componentType`);
        assert.equal(!!acc.normalized, !!def.quantization, `${where}: ${name} normalized`);
        assert.equal(acc.type, def.packing === 'texcoord' ? 'VEC2' : 'VEC4', `${where}: ${name} type`);
        assert.equal(acc.count, vertices, `${where}: ${name} count`);
      }
    });
  });

  // Every vertex keeps the coefficients of an input vertex at its world position and normal.
  const a = bakedVertices(input);
  const b = bakedVertices(output);
  const tol = step.tol ?? 1e-6;
  const posTol = (step.lossy ? 2e-4 : 1e-5) * a.diagonal;
  const minDot = step.lossy ? 0.999 : 0.99999;
  const fwd = matchVertices(a.vertices, b.vertices, posTol, minDot);
  assert.equal(fwd.unmatched, 0, `${stepName}: ${fwd.unmatched} of ${fwd.count} output vertices match no input vertex`);
  assert.ok(fwd.worst <= tol, `${stepName}: coefficients changed by up to ${fwd.worst} (limit ${tol})`);
  if (step.cover !== false) {
    const back = matchVertices(b.vertices, a.vertices, posTol, minDot);
    assert.equal(back.unmatched, 0, `${stepName}: ${back.unmatched} of ${back.count} input vertices are gone`);
  }
  const [na, nb] = [a.vertices.length, b.vertices.length];
  const relation = { same: nb === na, 'fewer-or-same': nb <= na, fewer: nb < na, more: nb > na }[step.vertices];
  assert.ok(relation, `${stepName}: ${na} → ${nb} vertices, expected ${step.vertices}`);

  // shbake reads the output and lists the primitives.
  const { stdout } = await shbake('inspect', '--json', outputFile);
  const inspected = JSON.parse(stdout);
  assert.equal(inspected.primitives.length, primitives, `${stepName}: shbake inspect lists ${inspected.primitives.length} primitives, expected ${primitives}`);
  manifest.push({ file: outputFile, reference: inputFile, primitives });
  return `${primitives} primitives, ${na} → ${nb} vertices, max |Δg| ${fwd.worst.toExponential(2)}`;
}

/** Runs a step by function with the extension registered; returns what was logged. */
async function runScript(step, input, out) {
  const lines = [];
  const io = scriptIO(lines);
  const doc = await io.read(input);
  await doc.transform(...step.fn());
  await io.write(out, doc);
  return lines.join('\n');
}

/** `${asset}.${step}` → the step's { out, log }, run once (the renders below reuse the outputs). */
const outputs = {};
function runStep(asset, stepName) {
  return (outputs[`${asset}.${stepName}`] ??= (async () => {
    const input = await bake(asset);
    const step = STEPS[stepName];
    const out = path.join(OUT, `${asset}.${stepName}.glb`);
    const log =
      PLAN[asset][1] === 'cli' || !step.fn
        ? Object.values(await run(process.execPath, [CLI, ...step.args, input, out, '--config', CONFIG])).join('\n')
        : await runScript(step, input, out);
    return { out, log };
  })());
}

await Promise.all([MeshoptSimplifier.ready, MeshoptEncoder.ready, MeshoptDecoder.ready]);

for (const [asset, [steps, how]] of Object.entries(PLAN)) {
  describe(`glTF-Transform on ${asset} (${how === 'cli' ? 'CLI' : 'functions; optimize by CLI'})`, { concurrency: 2 }, () => {
    let input;
    before(async () => {
      input = await bake(asset);
    });
    for (const stepName of steps) {
      const step = STEPS[stepName];
      test(stepName, async (t) => {
        if (!input) return t.skip('corpus not found');
        const { out, log } = await runStep(asset, stepName);
        const said = log.split('\n').filter((l) => l.includes(EXT));
        if (stepName === 'quantize-geometry') {
          assert.ok(readGltf(out).json.extensionsRequired?.includes('KHR_mesh_quantization'), 'quantize-geometry quantized nothing');
        }
        if (stepName === 'quantize' && !ASSETS[asset].args.includes('--quantize')) {
          // Float coefficients become 12-bit normalized integers: the extension re-expresses them.
          assert.ok(said.some((l) => l.includes('re-expressed')), `quantize: the re-expression is not said:\n${log}`);
        } else if (stepName !== 'quantize') {
          assert.deepEqual(said, [], `${stepName}: unexpected warnings from the extension`);
        }
        if (stepName === 'join' && asset === 'shapes') {
          // Seven sibling mesh nodes without materials: join must really merge them.
          assert.equal(countPrimitives(readGltf(out).json), 1, 'join did not merge the seven shapes');
        }
        t.diagnostic(`${asset} ${stepName}: ${await checkOutput(input, out, stepName, step)}`);
        if (stepName === 'simplify' && asset === 'helmet') {
          const [a, b] = [input, out].map((f) => bakedVertices(readGltf(f)).vertices.length);
          assert.ok(b < 0.8 * a, `simplify removed too few vertices to test anything: ${a} → ${b}`);
        }
      });
    }
  });
}

// ---------------------------------------------------------------------------------------------
// The pictures: `shbake render` and the three.js plugin on the helmet's step outputs

/** Steps that move no vertex (their coefficients are bit for bit the input's, checked above). */
const SAME_PICTURE = ['copy', 'dedup', 'weld', 'reorder', 'prune', 'resample'];
/** Steps whose outputs the three.js plugin must draw as `shbake render` does. */
const IN_THREE = ['weld', 'dedup', 'optimize', 'simplify', 'quantize'];
/**
 * `shbake render` of a step output against its input's: the largest mean |Δ| (fraction of 255)
 * and share of object pixels off by more than 2/255. The same triangles and coefficients give the
 * same pixels (measured: 0 everywhere, reorder included); the mean leaves room for a few pixels
 * where equal-depth triangles in a new order (reorder) could swap by a step or two.
 */
const SAME_MEAN = 1e-5, SAME_OVER2 = 0;
const RENDERS = path.join(OUT, 'renders');
mkdirSync(RENDERS, { recursive: true });
const ARTIFACTS = path.join(repoRoot, 'target/pipeline-test');

/** `shbake render` of `file` at the browser comparison's size into RENDERS/`png`; the decoded image. */
async function cpuRender(file, png, ...extra) {
  await shbake('render', file, '-o', path.join(RENDERS, png), '--width', `${W}`, '--height', `${H}`, ...extra);
  return decodePng(readFileSync(path.join(RENDERS, png)));
}

/**
 * A copy of a .glb whose material both renderers draw alike: `shbake render` samples no texture
 * and has no emissive term, so the base colour and emissive textures go and the base colour
 * becomes a mid grey (off the tone curve's shoulder, where a wrong coefficient shows). The
 * geometry and the coefficients keep their bytes.
 */
function plainMaterials(file, out) {
  const b = readFileSync(file);
  assert.equal(b.toString('latin1', 0, 4), 'glTF', `${file}: not a .glb`);
  const jlen = b.readUInt32LE(12);
  const json = JSON.parse(b.subarray(20, 20 + jlen).toString('utf8'));
  for (const m of json.materials ?? []) {
    m.pbrMetallicRoughness = { ...m.pbrMetallicRoughness, baseColorFactor: [0.5, 0.5, 0.5, 1] };
    delete m.pbrMetallicRoughness.baseColorTexture;
    delete m.emissiveTexture;
    delete m.emissiveFactor;
  }
  let chunk = Buffer.from(JSON.stringify(json));
  chunk = Buffer.concat([chunk, Buffer.alloc((4 - (chunk.length % 4)) % 4, 0x20)]);
  const rest = b.subarray(20 + jlen);
  const header = Buffer.alloc(20);
  header.write('glTF', 0, 'latin1');
  header.writeUInt32LE(2, 4);
  header.writeUInt32LE(20 + chunk.length + rest.length, 8);
  header.writeUInt32LE(chunk.length, 12);
  header.writeUInt32LE(0x4e4f534a, 16);
  writeFileSync(out, Buffer.concat([header, chunk, rest]));
}

const pct = (v, d = 3) => `${(100 * v).toFixed(d)} %`;

describe('shbake render of step outputs that move no vertex: the input\'s pixels (helmet)', () => {
  test('copy, dedup, weld, reorder, prune, resample; simplify does not pass', async (t) => {
    const input = await bake('helmet');
    if (!input) return t.skip('corpus not found');
    const reference = await cpuRender(input, 'helmet.cpu.png');
    const rows = [];
    for (const stepName of [...SAME_PICTURE, 'simplify']) {
      const { out } = await runStep('helmet', stepName);
      const c = compareImages(await cpuRender(out, `helmet.${stepName}.cpu.png`), reference);
      const share = c.over2 / c.maskPixels;
      const msg = `${stepName}: mean |Δ| ${pct(c.mean, 4)}, max ${pct(c.max, 1)}, ${c.over2} of ${c.maskPixels} object pixels off by > 2/255`;
      t.diagnostic(msg);
      rows.push([stepName, c, share]);
      assert.ok(c.maskPixels > 0.1 * W * H, `${msg}: too few object pixels`);
      if (stepName === 'simplify') {
        // The control: a step that does move vertices fails the bound.
        assert.ok(c.mean > SAME_MEAN || share > SAME_OVER2, `${msg}: the bound cannot tell a changed mesh`);
      } else {
        assert.ok(c.mean <= SAME_MEAN && share <= SAME_OVER2, `${msg} (limits: mean ${pct(SAME_MEAN, 4)}, ${pct(SAME_OVER2, 1)} of the pixels)`);
      }
    }
    console.log(`\n  shbake render, step output vs input (helmet)  mean|Δ|   max|Δ|  px off by >2/255 / object px`);
    for (const [name, c] of rows) console.log(`  ${name.padEnd(44)} ${pct(c.mean, 4).padStart(9)} ${pct(c.max, 1).padStart(7)}  ${c.over2} / ${c.maskPixels}`);
  });
});

const browserMissing = missingPrerequisite();
if (browserMissing && CI) {
  test('three.js renders of step outputs: prerequisites (CI=true: required)', () => assert.fail(browserMissing));
} else if (browserMissing) {
  console.log(`skipping the three.js renders of step outputs: ${browserMissing}`);
} else {
  describe('step outputs in the three.js plugin and shbake render: the same picture (helmet)', () => {
    const results = [];
    const state = {};
    const { open, shot, check } = harness('three', state, results, ARTIFACTS);
    before(async () => {
      mkdirSync(ARTIFACTS, { recursive: true });
      Object.assign(state, await launch(OUT));
    });
    after(async () => {
      printResults('helmet, three.js', results);
      await state.close?.();
    });

    /** Plain-material copy of `file`, its CPU render, and the three.js plugin's picture of it. */
    async function both(file, name) {
      const plain = `helmet.${name}.plain.glb`;
      plainMaterials(file, path.join(RENDERS, plain));
      await cpuRender(path.join(RENDERS, plain), `helmet.${name}.plain.cpu.png`);
      await open(`renders/${plain}`, '', { primitives: 1 });
      return { img: await shot(), cpu: `renders/helmet.${name}.plain.cpu.png` };
    }

    for (const stepName of ['baked', ...IN_THREE]) {
      test(stepName === 'baked' ? 'the baked input' : stepName, async (t) => {
        const input = await bake('helmet');
        if (!input) return t.skip('corpus not found');
        const file = stepName === 'baked' ? input : (await runStep('helmet', stepName)).out;
        const { img, cpu } = await both(file, stepName);
        check(t, stepName, img, cpu, { coverage: 0.1 });
        if (stepName === 'quantize') {
          // The control: the same file lit from another side must not pass.
          const plain = path.join(RENDERS, 'helmet.quantize.plain.glb');
          await cpuRender(plain, 'helmet.quantize.plain.rot90.cpu.png', '--env', path.join(repoRoot, 'samples/default_env.hdr'), '--rotate-y', '90');
          check(t, 'quantize-vs-rotated-env', img, 'renders/helmet.quantize.plain.rot90.cpu.png', { coverage: 0.1, expectDifferent: true });
        }
      });
    }
  });
}

// ---------------------------------------------------------------------------------------------
// gltfpack

describe('gltfpack', { concurrency: 2 }, () => {
  test('before the bake: its output bakes', async (t) => {
    const src = corpusFile('DamagedHelmet/glTF-Binary/DamagedHelmet.glb');
    if (!src) return t.skip('corpus not found');
    const packed = path.join(OUT, 'gltfpack-helmet.glb');
    await run(process.execPath, [GLTFPACK, '-i', src, '-o', packed]);
    const pj = readGltf(packed).json;
    assert.ok(pj.extensionsRequired?.includes('KHR_mesh_quantization'), 'gltfpack quantized nothing: the test would not test it');
    const out = path.join(OUT, 'gltfpack-helmet.baked.glb');
    await shbake('bake', packed, '--samples', SAMPLES, '-o', out);
    const doc = readGltf(out);
    const n = countPrimitives(doc.json);
    assert.equal(n, 1);
    const { vertices } = bakedVertices(doc);
    assert.equal(vertices.length, pj.accessors[pj.meshes[0].primitives[0].attributes.POSITION].count);
    assert.ok(vertices.every((v) => v.g[0] >= 0 && v.g.every(Number.isFinite)), 'coefficients not finite, or negative g_0');
    assert.ok(vertices.filter((v) => v.g[0] > 0.1).length > vertices.length / 2, 'coefficients not baked');
    await shbake('inspect', out);
    manifest.push({ file: out, reference: packed, primitives: n });
  });

  test('after the bake: drops the extension whatever the flags', async (t) => {
    const input = await bake('helmet');
    if (!input) return t.skip('corpus not found');
    for (const flags of [[], ['-kv'], ['-kv', '-noq', '-vtf', '-ke']]) {
      const out = path.join(OUT, `helmet.gltfpack${flags.join('')}.glb`);
      await run(process.execPath, [GLTFPACK, '-i', input, '-o', out, ...flags]);
      const j = readGltf(out).json;
      assert.ok(!j.extensionsUsed?.includes(EXT) && !j.extensions?.[EXT], `gltfpack ${flags.join(' ')} kept the root object: update README's Pipelines`);
      assert.equal(countPrimitives(j), 0, `gltfpack ${flags.join(' ')} kept a primitive object: update README's Pipelines`);
    }
  });
});

test('without the extension registered, glTF-Transform loses the bake', async (t) => {
  const input = await bake('helmet');
  if (!input) return t.skip('corpus not found');
  const out = path.join(OUT, 'helmet.prune-unregistered.glb');
  await run(process.execPath, [CLI, 'prune', input, out]);
  const j = readGltf(out).json;
  assert.ok(!j.extensionsUsed?.includes(EXT) && countPrimitives(j) === 0, 'the extension survived: update README\'s Pipelines');
  // The coefficient sets no material samples are gone too.
  assert.deepEqual(Object.keys(j.meshes[0].primitives[0].attributes).filter((a) => a.startsWith('TEXCOORD_')), ['TEXCOORD_0']);
});

test('without the extension registered, the sets left behind are named by inspect and replaced by a bake', async (t) => {
  const input = await bake('helmet');
  if (!input) return t.skip('corpus not found');
  const dropped = path.join(OUT, 'helmet.copy-unregistered.glb');
  await run(process.execPath, [CLI, 'copy', input, dropped]);
  const sets = (file) => Object.keys(readGltf(file).json.meshes[0].primitives[0].attributes).filter((a) => a.startsWith('TEXCOORD_')).sort();
  assert.ok(!readGltf(dropped).json.extensionsUsed?.includes(EXT), 'the extension survived: update README\'s Pipelines');
  assert.deepEqual(sets(dropped), sets(input), 'copy kept the coefficient sets as anonymous TEXCOORD sets');
  await assert.rejects(shbake('inspect', dropped), (e) => {
    assert.match(e.message, /failed \(3\)/);
    assert.match(e.message, /orphaned coefficient sets \(no EXT_sh_radiance_transfer object\): 1/);
    assert.match(e.message, /mesh 0 primitive 0: TEXCOORD_1\.\.TEXCOORD_5 \(3 bands\)/);
    return true;
  });
  const again = path.join(OUT, 'helmet.copy-unregistered.rebaked.glb');
  const { stderr } = await shbake('bake', dropped, '--samples', SAMPLES, '-o', again);
  assert.match(stderr, /replaced coefficient sets that had lost their EXT_sh_radiance_transfer object/);
  assert.deepEqual(sets(again), sets(input), 'the re-bake stacked new sets beside the old ones');
  await shbake('inspect', again);
});

// ---------------------------------------------------------------------------------------------
// glTF-Transform before the bake

describe('glTF-Transform before the bake', { concurrency: 2 }, () => {
  for (const [name, rel, ext] of [
    ['Draco', 'Duck/glTF-Draco/Duck.gltf', 'KHR_draco_mesh_compression'],
    ['meshopt', 'gltf-transform/BoxMeshopt.glb', 'EXT_meshopt_compression'],
  ]) {
    test(`a ${name} asset decompressed by glTF-Transform bakes`, async (t) => {
      const src = corpusFile(rel);
      if (!src) return t.skip('corpus not found');
      const io = new NodeIO()
        .registerExtensions(ALL_EXTENSIONS)
        .registerDependencies({ 'draco3d.decoder': await draco3d.createDecoderModule(), 'meshopt.decoder': MeshoptDecoder });
      const doc = await io.read(src);
      // Disposing the compression extension makes the writer store plain accessors.
      for (const e of doc.getRoot().listExtensionsUsed()) if (e.extensionName === ext) e.dispose();
      const plain = path.join(OUT, `${name}-decompressed.glb`);
      await io.write(plain, doc);
      assert.ok(!readGltf(plain).json.extensionsUsed?.includes(ext), `${ext} still used`);
      const out = path.join(OUT, `${name}-decompressed.baked.glb`);
      await shbake('bake', plain, '--samples', SAMPLES, '-o', out);
      const n = countPrimitives(readGltf(out).json);
      assert.ok(n >= 1, 'nothing baked');
      manifest.push({ file: out, reference: plain, primitives: n });
    });
  }

  test('optimize without compression (weld, simplify, join, …), then the bake', async (t) => {
    const src = corpusFile('DamagedHelmet/glTF-Binary/DamagedHelmet.glb');
    if (!src) return t.skip('corpus not found');
    const optimized = path.join(OUT, 'helmet-optimized.glb');
    await run(process.execPath, [CLI, 'optimize', src, optimized, '--compress', 'false', '--texture-compress', 'false', '--simplify-ratio', '0.5', '--simplify-error', '0.01']);
    const oj = readGltf(optimized).json;
    const before = readGltf(src).json;
    assert.ok(oj.accessors[oj.meshes[0].primitives[0].attributes.POSITION].count < 0.8 * before.accessors[before.meshes[0].primitives[0].attributes.POSITION].count, 'optimize simplified nothing');
    const out = path.join(OUT, 'helmet-optimized.baked.glb');
    await shbake('bake', optimized, '--samples', SAMPLES, '-o', out);
    assert.equal(countPrimitives(readGltf(out).json), 1);
    manifest.push({ file: out, reference: optimized, primitives: 1 });
  });
});

// ---------------------------------------------------------------------------------------------
// From a script

/** A NodeIO with every glTF-Transform extension and ours, logging into `lines`. */
function scriptIO(lines) {
  const logger = new Logger(Logger.Verbosity.WARN);
  logger.warn = (m) => lines.push(m);
  return new NodeIO().setLogger(logger).registerExtensions([...ALL_EXTENSIONS, EXTSHRadianceTransfer]);
}

describe('from a script', () => {
  test('dedup, weld, flatten, join, prune by function keep the transfer', async (t) => {
    const input = await bake('shapes');
    if (!input) return t.skip('corpus not found');
    const lines = [];
    const io = scriptIO(lines);
    const doc = await io.read(input);
    await doc.transform(dedup(), weld(), flatten(), join(), prune());
    const ext = doc.getRoot().listExtensionsUsed().find((e) => e.extensionName === EXT);
    const prims = doc.getRoot().listMeshes().flatMap((m) => m.listPrimitives());
    assert.equal(prims.length, 1);
    const c = ext.readCoefficients(prims[0]);
    assert.equal(c.bands, 3);
    assert.equal(c.data.length, c.values * prims[0].getAttribute('POSITION').getCount());
    const out = path.join(OUT, 'shapes.script.glb');
    await io.write(out, doc);
    t.diagnostic(await checkOutput(input, out, 'script', { vertices: 'same' }));
  });

  test('a primitive that lost coefficient sets loses the rest and its object, with a warning', async (t) => {
    const input = await bake('truck');
    if (!input) return t.skip('corpus not found');
    const lines = [];
    const io = scriptIO(lines);
    const doc = await io.read(input);
    const prim = doc.getRoot().listMeshes()[1].listPrimitives()[0];
    const victim = prim.listSemantics().find((s) => s.startsWith('_SHRT') && s.endsWith('_2'));
    assert.ok(victim, `no in-memory coefficient attribute: ${prim.listSemantics()}`);
    prim.setAttribute(victim, null);
    const out = path.join(OUT, 'truck.lost-set.glb');
    await io.write(out, doc);
    assert.ok(lines.some((l) => l.includes('removed some of the coefficient attributes') && l.includes('mesh 1')), lines.join('\n'));
    const j = readGltf(out).json;
    const written = j.meshes[1].primitives[0];
    assert.equal(written.extensions?.[EXT], undefined);
    assert.deepEqual(Object.keys(written.attributes).sort(), ['NORMAL', 'POSITION', 'TEXCOORD_0']);
    assert.equal(countPrimitives(j), countPrimitives(readGltf(input).json) - 1);
  });

  test('a baked light follows its set when prune renumbers the TEXCOORD sets', async (t) => {
    const input = await bake('helmet');
    if (!input) return t.skip('corpus not found');
    const io = scriptIO([]);
    const doc = await io.read(input);
    // Without textures the helmet's TEXCOORD_0 is unused: prune drops it, the sets move down.
    for (const m of doc.getRoot().listMaterials()) {
      m.setBaseColorTexture(null).setNormalTexture(null).setOcclusionTexture(null).setEmissiveTexture(null).setMetallicRoughnessTexture(null);
    }
    await doc.transform(prune());
    const out = path.join(OUT, 'helmet.untextured-prune.glb');
    await io.write(out, doc);
    const [before, after] = [input, out].map((f) => readGltf(f).json.meshes[0].primitives[0]);
    assert.deepEqual(before.extensions[EXT].lights, [{ attribute: 'TEXCOORD_5', component: 1, environment: 0, light: 0 }]);
    assert.deepEqual(after.extensions[EXT].lights, [{ attribute: 'TEXCOORD_4', component: 1, environment: 0, light: 0 }]);
    assert.ok(!('TEXCOORD_5' in after.attributes), 'the sets did not move down');
    // Every vertex keeps its light value too (read where each output's `lights` names it).
    t.diagnostic(await checkOutput(input, out, 'untextured prune', { vertices: 'same' }));
  });

  test('a light whose node a script removed is written without node, with a warning', async (t) => {
    const input = await bake('shapes-light');
    if (!input) return t.skip('corpus not found');
    const lines = [];
    const io = scriptIO(lines);
    const doc = await io.read(input);
    const env = doc.getRoot().getExtension(EXT);
    const node = env.getLightNode(0, 0);
    assert.ok(node?.getExtension('KHR_lights_punctual'), 'the light node is not a reference to the node with the light');
    node.dispose();
    const out = path.join(OUT, 'shapes-light.node-removed.glb');
    await io.write(out, doc);
    assert.ok(lines.some((l) => l.includes('the nodes of lights 0/0 (environment/light) are not written')), lines.join('\n'));
    const light = readGltf(out).json.extensions[EXT].environments[0].lights[0];
    assert.equal(light.mode, 'light');
    assert.equal(light.node, undefined);
  });

  test('malformed input is refused naming the primitive and the problem', async (t) => {
    const input = await bake('helmet');
    if (!input) return t.skip('corpus not found');
    const io = scriptIO([]);
    const jsonDoc = await io.readAsJSON(input);
    const def = jsonDoc.json.meshes[0].primitives[0].extensions[EXT];
    def.attributes = def.attributes.slice(0, 4);
    await assert.rejects(io.readJSON(jsonDoc), /\/meshes\/0\/primitives\/0.*attributes must list 5 names/);
    const again = await io.readAsJSON(input);
    delete again.json.meshes[0].primitives[0].attributes.TEXCOORD_3;
    await assert.rejects(io.readJSON(again), /\/meshes\/0\/primitives\/0.*TEXCOORD_3 is not on the primitive/);
  });

  test('a document written without changes keeps its bytes of coefficients', async (t) => {
    const input = await bake('helmet-custom-u16');
    if (!input) return t.skip('corpus not found');
    const io = scriptIO([]);
    const doc = await io.read(input);
    const out = path.join(OUT, 'helmet-custom-u16.script-copy.glb');
    await io.write(out, doc);
    const a = readGltf(input);
    const b = readGltf(out);
    const pa = a.json.meshes[0].primitives[0];
    const pb = b.json.meshes[0].primitives[0];
    assert.deepEqual(pb.extensions[EXT], pa.extensions[EXT]);
    for (const name of pa.extensions[EXT].attributes) {
      assert.deepEqual(accessor(b, pb.attributes[name]), accessor(a, pa.attributes[name]), name);
    }
  });
});
