// Finds the copy of a package that the running program (process.argv[1], e.g. the
// gltf-transform CLI or a script) resolves, and imports its ES module entry. The extension's
// classes must extend the very classes the program's Document and transforms use; a second copy
// of @gltf-transform/core would give a class that the program's `instanceof` checks reject.
import { existsSync, readFileSync, realpathSync } from 'node:fs';
import path from 'node:path';
import { pathToFileURL } from 'node:url';

/** The ES module entry of a package.json: exports["."] under "import"/"default", else module/main. */
function esmEntry(pkg) {
  let e = pkg.exports;
  if (e && typeof e === 'object' && !Array.isArray(e) && '.' in e) e = e['.'];
  while (e && typeof e === 'object' && !Array.isArray(e)) e = e.import ?? e.default ?? e.node;
  return typeof e === 'string' ? e : (pkg.module ?? pkg.main ?? 'index.js');
}

/**
 * Imports package `name` as Node would resolve it from `from` (a file; default: the running
 * program's main script). Throws naming the package and the folder searched when it is absent.
 */
export async function importFrom(name, from = process.argv[1]) {
  if (!from) throw new Error(`cannot find ${name}: no main script to resolve it from`);
  let dir = path.dirname(realpathSync(from));
  for (;;) {
    const pkgDir = path.join(dir, 'node_modules', name);
    const pkgJson = path.join(pkgDir, 'package.json');
    if (path.basename(dir) !== 'node_modules' && existsSync(pkgJson)) {
      const pkg = JSON.parse(readFileSync(pkgJson, 'utf8'));
      return import(pathToFileURL(path.join(pkgDir, esmEntry(pkg))).href);
    }
    const up = path.dirname(dir);
    if (up === dir) throw new Error(`cannot find ${name} in node_modules above ${path.dirname(realpathSync(from))}`);
    dir = up;
  }
}
