// A tiny static file server for the three.js and Babylon.js example pages and the browser test
// (Node built-ins only).
//
//   node tests/browser/serve.mjs [--port 8080] [--mount /data=DIR ...]
//
// Serves the repository root at /, the packages of tests/browser/node_modules at /vendor/ (three.js
// at /vendor/three/, Babylon.js at /vendor/@babylonjs/core/ and /vendor/@babylonjs/loaders/), and
// each --mount PREFIX=DIR. Listens on 127.0.0.1 only. Then open
//   http://127.0.0.1:8080/spec/EXT_sh_radiance_transfer/three/example.html?model=/data/scene.glb
import { createServer } from 'node:http';
import { stat, readFile } from 'node:fs/promises';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
export const repoRoot = path.resolve(here, '..', '..');
export const vendorDir = path.join(here, 'node_modules');

const TYPES = {
  '.html': 'text/html; charset=utf-8',
  '.js': 'text/javascript; charset=utf-8',
  '.mjs': 'text/javascript; charset=utf-8',
  '.json': 'application/json',
  '.css': 'text/css',
  '.png': 'image/png',
  '.glb': 'model/gltf-binary',
  '.gltf': 'model/gltf+json',
  '.bin': 'application/octet-stream',
  '.hdr': 'application/octet-stream',
  '.exr': 'application/octet-stream',
};

/**
 * Starts the server; `mounts` maps URL prefixes ("/data/") to folders (added to the defaults).
 * Resolves to `{ server, url }` once listening (port 0 picks a free port).
 */
export function serve({ port = 0, mounts = {} } = {}) {
  const table = Object.entries({ '/vendor/': vendorDir, ...mounts, '/': repoRoot })
    .map(([prefix, dir]) => [prefix.endsWith('/') ? prefix : `${prefix}/`, path.resolve(dir)])
    .sort((a, b) => b[0].length - a[0].length);
  const server = createServer(async (req, res) => {
    try {
      const url = new URL(req.url, 'http://localhost');
      const pathname = decodeURIComponent(url.pathname);
      const [prefix, dir] = table.find(([p]) => pathname.startsWith(p));
      const file = path.resolve(dir, `.${pathname.slice(prefix.length - 1)}`);
      if (file !== dir && !file.startsWith(dir + path.sep)) throw Object.assign(new Error('outside'), { code: 'EACCES' });
      const s = await stat(file);
      if (!s.isFile()) throw Object.assign(new Error('not a file'), { code: 'ENOENT' });
      const body = await readFile(file);
      res.writeHead(200, {
        'content-type': TYPES[path.extname(file).toLowerCase()] ?? 'application/octet-stream',
        'content-length': body.length,
        // Packages never change during a run (and Babylon.js is hundreds of modules per page load);
        // everything else (bakes, the plugins) is read fresh.
        'cache-control': prefix === '/vendor/' ? 'max-age=3600' : 'no-store',
      });
      res.end(req.method === 'HEAD' ? undefined : body);
    } catch (e) {
      const code = e.code === 'ENOENT' || e.code === 'ENOTDIR' ? 404 : e.code === 'EACCES' ? 403 : 500;
      res.writeHead(code, { 'content-type': 'text/plain' });
      res.end(`${code} ${req.url}\n`);
    }
  });
  return new Promise((resolve, reject) => {
    server.once('error', reject);
    server.listen(port, '127.0.0.1', () => {
      resolve({ server, url: `http://127.0.0.1:${server.address().port}` });
    });
  });
}

if (process.argv[1] && path.resolve(process.argv[1]) === fileURLToPath(import.meta.url)) {
  const args = process.argv.slice(2);
  let port = 8080;
  const mounts = {};
  for (let i = 0; i < args.length; i++) {
    if (args[i] === '--port') port = Number(args[++i]);
    else if (args[i] === '--mount') {
      const [prefix, dir] = args[++i].split('=');
      mounts[prefix] = dir;
    } else {
      console.error('usage: node serve.mjs [--port N] [--mount /prefix=DIR ...]');
      process.exit(2);
    }
  }
  const { url } = await serve({ port, mounts });
  console.log(`serving ${repoRoot} at ${url}/ (tests/browser/node_modules at ${url}/vendor/)`);
  console.log(`examples: ${url}/spec/EXT_sh_radiance_transfer/three/example.html`);
  console.log(`          ${url}/spec/EXT_sh_radiance_transfer/babylon/example.html`);
}
