// The test's own reader of glTF outputs (.glb or .gltf with external/data-URI buffers): accessors
// of every component type (normalized or not, strided, sparse), node world matrices, and each
// primitive's world-space vertices with its EXT_sh_radiance_transfer coefficients decoded per the
// spec (eq. 10, 13, 15). Independent of glTF-Transform and of the extension under test.
import { readFileSync } from 'node:fs';
import path from 'node:path';

const EXT = 'EXT_sh_radiance_transfer';
const COMPONENTS = { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4, MAT4: 16 };
const READ = {
  5120: [1, (v, o) => v.getInt8(o), 127],
  5121: [1, (v, o) => v.getUint8(o), 255],
  5122: [2, (v, o) => v.getInt16(o, true), 32767],
  5123: [2, (v, o) => v.getUint16(o, true), 65535],
  5125: [4, (v, o) => v.getUint32(o, true), 4294967295],
  5126: [4, (v, o) => v.getFloat32(o, true), 1],
};

/** { json, buffers } of a .glb or .gltf file. */
export function readGltf(file) {
  const bytes = readFileSync(file);
  let json;
  let bin = null;
  if (bytes.subarray(0, 4).toString('latin1') === 'glTF') {
    const jlen = bytes.readUInt32LE(12);
    json = JSON.parse(bytes.subarray(20, 20 + jlen).toString('utf8'));
    const bo = 20 + jlen;
    if (bo < bytes.length) bin = bytes.subarray(bo + 8, bo + 8 + bytes.readUInt32LE(bo));
  } else {
    json = JSON.parse(bytes.toString('utf8'));
  }
  const buffers = (json.buffers || []).map((b) => {
    if (b.uri === undefined) return bin;
    if (b.uri.startsWith('data:')) return Buffer.from(b.uri.split(',')[1], 'base64');
    return readFileSync(path.join(path.dirname(file), decodeURIComponent(b.uri)));
  });
  return { json, buffers };
}

/** Accessor `index` as an array of elements (arrays of numbers, normalized ints decoded). */
export function accessor(doc, index) {
  const acc = doc.json.accessors[index];
  const n = COMPONENTS[acc.type];
  const [size, get, max] = READ[acc.componentType];
  const decode = (x) => (acc.normalized ? Math.max(x / max, -1) : x);
  const out = Array.from({ length: acc.count }, () => new Array(n).fill(0));
  if (acc.bufferView !== undefined) {
    const view = doc.json.bufferViews[acc.bufferView];
    const buf = doc.buffers[view.buffer];
    const dv = new DataView(buf.buffer, buf.byteOffset + (view.byteOffset || 0) + (acc.byteOffset || 0));
    const stride = view.byteStride || n * size;
    for (let e = 0; e < acc.count; e++) for (let c = 0; c < n; c++) out[e][c] = decode(get(dv, e * stride + c * size));
  }
  if (acc.sparse) {
    const s = acc.sparse;
    const [isize, iget] = READ[s.indices.componentType];
    const iv = doc.json.bufferViews[s.indices.bufferView];
    const ib = doc.buffers[iv.buffer];
    const idv = new DataView(ib.buffer, ib.byteOffset + (iv.byteOffset || 0) + (s.indices.byteOffset || 0));
    const vv = doc.json.bufferViews[s.values.bufferView];
    const vb = doc.buffers[vv.buffer];
    const vdv = new DataView(vb.buffer, vb.byteOffset + (vv.byteOffset || 0) + (s.values.byteOffset || 0));
    for (let i = 0; i < s.count; i++) {
      const e = iget(idv, i * isize);
      for (let c = 0; c < n; c++) out[e][c] = decode(get(vdv, (i * n + c) * size));
    }
  }
  return out;
}

function mul(a, b) {
  const o = new Array(16).fill(0);
  for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) for (let k = 0; k < 4; k++) o[c * 4 + r] += a[k * 4 + r] * b[c * 4 + k];
  return o;
}

function localMatrix(node) {
  if (node.matrix) return node.matrix;
  const [x, y, z, w] = node.rotation || [0, 0, 0, 1];
  const [sx, sy, sz] = node.scale || [1, 1, 1];
  const [tx, ty, tz] = node.translation || [0, 0, 0];
  return [
    (1 - 2 * (y * y + z * z)) * sx, 2 * (x * y + z * w) * sx, 2 * (x * z - y * w) * sx, 0,
    2 * (x * y - z * w) * sy, (1 - 2 * (x * x + z * z)) * sy, 2 * (y * z + x * w) * sy, 0,
    2 * (x * z + y * w) * sz, 2 * (y * z - x * w) * sz, (1 - 2 * (x * x + y * y)) * sz, 0,
    tx, ty, tz, 1,
  ];
}

/** Node index → world matrix (column-major) for every node of the default scene (or scene 0). */
export function nodeWorlds(doc) {
  const out = new Map();
  const scene = doc.json.scenes?.[doc.json.scene ?? 0];
  const visit = (ni, parent) => {
    const world = mul(parent, localMatrix(doc.json.nodes[ni]));
    out.set(ni, world);
    for (const c of doc.json.nodes[ni].children || []) visit(c, world);
  };
  for (const ni of scene?.nodes || []) visit(ni, [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);
  return out;
}

/** [{ node, mesh, world }] for every mesh node of the default scene (or scene 0). */
export function meshPlacements(doc) {
  const out = [];
  const scene = doc.json.scenes?.[doc.json.scene ?? 0];
  const visit = (ni, parent) => {
    const node = doc.json.nodes[ni];
    const world = mul(parent, localMatrix(node));
    if (node.mesh !== undefined) out.push({ node: ni, mesh: node.mesh, world });
    for (const c of node.children || []) visit(c, world);
  };
  for (const ni of scene?.nodes || []) visit(ni, [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);
  return out;
}

/**
 * Coefficients of one primitive, vertex-major, per the spec: channels·n² numbers per vertex, then
 * one per baked light (README "Lights"), read where its `lights` entry names it (attribute and
 * component), not where the packing rule would put it.
 */
export function coefficients(doc, prim) {
  const ext = prim.extensions?.[EXT];
  const channels = ext.channels ?? 1;
  const values = channels * ext.bands * ext.bands;
  const c = ext.packing === 'texcoord' ? 2 : 4;
  const sets = ext.attributes.map((name) => accessor(doc, prim.attributes[name]));
  const lights = (ext.lights ?? []).map((l) => ({ set: accessor(doc, prim.attributes[l.attribute]), component: l.component }));
  const q = ext.quantization;
  const decode = (k, x) => (q ? q.offset[k] + q.scale[k] * x : x);
  return sets[0].map((_, v) => {
    const out = new Array(values + lights.length);
    for (let k = 0; k < values; k++) out[k] = decode(k, sets[Math.floor(k / c)][v][k % c]);
    lights.forEach((l, j) => (out[values + j] = decode(values + j, l.set[v][l.component])));
    return out;
  });
}

/**
 * Every vertex of every baked primitive placement of the scene in world space:
 * { p: [x,y,z], n: [x,y,z] (unit), g: coefficients }; plus the bounding-box diagonal.
 */
export function bakedVertices(doc) {
  const vertices = [];
  for (const { mesh, world } of meshPlacements(doc)) {
    for (const prim of doc.json.meshes[mesh].primitives) {
      if (!prim.extensions?.[EXT]) continue;
      const pos = accessor(doc, prim.attributes.POSITION);
      const nor = accessor(doc, prim.attributes.NORMAL);
      const g = coefficients(doc, prim);
      const m = world;
      // Normal matrix: inverse transpose of the upper 3×3 (cofactors; the scale drops out on normalizing).
      const a = [m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]];
      const cof = [
        a[4] * a[8] - a[5] * a[7], a[5] * a[6] - a[3] * a[8], a[3] * a[7] - a[4] * a[6],
        a[2] * a[7] - a[1] * a[8], a[0] * a[8] - a[2] * a[6], a[1] * a[6] - a[0] * a[7],
        a[1] * a[5] - a[2] * a[4], a[2] * a[3] - a[0] * a[5], a[0] * a[4] - a[1] * a[3],
      ];
      for (let v = 0; v < pos.length; v++) {
        const [x, y, z] = pos[v];
        const p = [0, 1, 2].map((r) => m[r] * x + m[4 + r] * y + m[8 + r] * z + m[12 + r]);
        const [nx, ny, nz] = nor[v];
        const nn = [0, 1, 2].map((r) => cof[r * 3] * nx + cof[r * 3 + 1] * ny + cof[r * 3 + 2] * nz);
        const len = Math.hypot(...nn) || 1;
        vertices.push({ p, n: nn.map((c) => c / len), g: g[v] });
      }
    }
  }
  const lo = [Infinity, Infinity, Infinity];
  const hi = [-Infinity, -Infinity, -Infinity];
  for (const { p } of vertices) for (let i = 0; i < 3; i++) (lo[i] = Math.min(lo[i], p[i])), (hi[i] = Math.max(hi[i], p[i]));
  return { vertices, diagonal: Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) };
}

/**
 * For each vertex of `probe`, the smallest max-abs coefficient difference to a vertex of `ref`
 * within `posTol` (world distance) whose normal agrees to `minDot`; Infinity where none is that
 * close. Returns { worst, unmatched, count }.
 */
export function matchVertices(ref, probe, posTol, minDot) {
  const cell = posTol * 2;
  const key = (p) => p.map((c) => Math.floor(c / cell)).join(',');
  const grid = new Map();
  for (const v of ref) {
    const k = key(v.p);
    if (!grid.has(k)) grid.set(k, []);
    grid.get(k).push(v);
  }
  let worst = 0;
  let unmatched = 0;
  for (const v of probe) {
    const [cx, cy, cz] = v.p.map((c) => Math.floor(c / cell));
    let best = Infinity;
    for (let dx = -1; dx <= 1; dx++)
      for (let dy = -1; dy <= 1; dy++)
        for (let dz = -1; dz <= 1; dz++) {
          for (const r of grid.get(`${cx + dx},${cy + dy},${cz + dz}`) || []) {
            if (Math.hypot(r.p[0] - v.p[0], r.p[1] - v.p[1], r.p[2] - v.p[2]) > posTol) continue;
            if (r.n[0] * v.n[0] + r.n[1] * v.n[1] + r.n[2] * v.n[2] < minDot) continue;
            let d = 0;
            for (let k = 0; k < v.g.length; k++) d = Math.max(d, Math.abs(r.g[k] - v.g[k]));
            best = Math.min(best, d);
          }
        }
    if (best === Infinity) unmatched++;
    else worst = Math.max(worst, best);
  }
  return { worst, unmatched, count: probe.length };
}
