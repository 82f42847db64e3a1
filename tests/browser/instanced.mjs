// A generated EXT_mesh_gpu_instancing asset for the browser test: a 8×8 floor (mesh 0) and a
// unit box (mesh 1) placed by node 1 at x = −3, −1, 1, 3 on the floor, the third instance turned
// by 45° about +Y. Baked, the turned box (and, shadowed, every box) is an instance group of its own.
import { writeFileSync } from 'node:fs';
import path from 'node:path';

function box() {
  const P = [], N = [], I = [];
  for (let ax = 0; ax < 3; ax++) {
    for (const s of [1, -1]) {
      const u = (ax + 1) % 3, v = (ax + 2) % 3, b = P.length;
      for (const [a, c] of [[-1, -1], [1, -1], [1, 1], [-1, 1]]) {
        const p = [0, 0.5, 0];
        p[ax] += 0.5 * s; p[u] += 0.5 * a; p[v] += 0.5 * c;
        const n = [0, 0, 0];
        n[ax] = s;
        P.push(p); N.push(n);
      }
      I.push(...(s > 0 ? [b, b + 1, b + 2, b, b + 2, b + 3] : [b, b + 2, b + 1, b, b + 3, b + 2]));
    }
  }
  return { P, N, I };
}

function floor(half, seg) {
  const P = [], N = [], I = [];
  for (let j = 0; j <= seg; j++) {
    for (let i = 0; i <= seg; i++) {
      P.push([-half + (2 * half * i) / seg, 0, -half + (2 * half * j) / seg]);
      N.push([0, 1, 0]);
    }
  }
  for (let j = 0; j < seg; j++) {
    for (let i = 0; i < seg; i++) {
      const a = j * (seg + 1) + i, b = a + 1, c = a + seg + 1, d = c + 1;
      I.push(a, c, b, b, c, d);
    }
  }
  return { P, N, I };
}

/** Writes `row.gltf` + `row.bin` into `dir`; returns the .gltf path. */
export function writeInstancedRow(dir) {
  const chunks = [], bufferViews = [], accessors = [];
  let length = 0;
  const add = (array, componentType, type, count, extra = {}) => {
    const bytes = Buffer.from(array.buffer);
    bufferViews.push({ buffer: 0, byteOffset: length, byteLength: bytes.length });
    chunks.push(bytes);
    length += bytes.length;
    accessors.push({ bufferView: bufferViews.length - 1, componentType, count, type, ...extra });
    return accessors.length - 1;
  };
  const meshes = [];
  for (const { P, N, I } of [floor(4, 40), box()]) {
    const min = [0, 1, 2].map((k) => Math.min(...P.map((p) => p[k])));
    const max = [0, 1, 2].map((k) => Math.max(...P.map((p) => p[k])));
    const position = add(new Float32Array(P.flat()), 5126, 'VEC3', P.length, { min, max });
    const normal = add(new Float32Array(N.flat()), 5126, 'VEC3', N.length);
    const indices = add(new Uint32Array(I), 5125, 'SCALAR', I.length);
    meshes.push({ primitives: [{ attributes: { POSITION: position, NORMAL: normal }, indices, material: 0 }] });
  }
  const t = add(new Float32Array([-3, 0, 0, -1, 0, 0, 1, 0, 0, 3, 0, 0]), 5126, 'VEC3', 4);
  const h = Math.PI / 8;
  const r = add(new Float32Array([0, 0, 0, 1, 0, 0, 0, 1, 0, Math.sin(h), 0, Math.cos(h), 0, 0, 0, 1]), 5126, 'VEC4', 4);
  const json = {
    asset: { version: '2.0' },
    scene: 0,
    scenes: [{ nodes: [0, 1] }],
    extensionsUsed: ['EXT_mesh_gpu_instancing'],
    nodes: [{ mesh: 0 }, { mesh: 1, extensions: { EXT_mesh_gpu_instancing: { attributes: { TRANSLATION: t, ROTATION: r } } } }],
    materials: [{ pbrMetallicRoughness: { baseColorFactor: [0.8, 0.8, 0.8, 1], metallicFactor: 0 } }],
    meshes,
    buffers: [{ uri: 'row.bin', byteLength: length }],
    bufferViews,
    accessors,
  };
  writeFileSync(path.join(dir, 'row.bin'), Buffer.concat(chunks));
  const file = path.join(dir, 'row.gltf');
  writeFileSync(file, JSON.stringify(json));
  return file;
}
