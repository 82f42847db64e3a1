// Usage: node validate.mjs FILE
// Runs the Khronos glTF-Validator on FILE (.gltf or .glb, external resources resolved relative to
// it), prints the report JSON on stdout and exits 1 when the report has errors (2 on usage/IO).
import { readFile } from 'node:fs/promises';
import path from 'node:path';
import validator from 'gltf-validator';

const file = process.argv[2];
if (!file) {
  console.error('usage: node validate.mjs FILE');
  process.exit(2);
}
const full = path.resolve(file);
let bytes;
try {
  bytes = new Uint8Array(await readFile(full));
} catch (e) {
  console.error(`${file}: ${e.message}`);
  process.exit(2);
}
const report = await validator.validateBytes(bytes, {
  uri: path.basename(full),
  maxIssues: 0,
  externalResourceFunction: async (uri) =>
    new Uint8Array(await readFile(path.resolve(path.dirname(full), decodeURIComponent(uri)))),
});
// exitCode, not process.exit(): exit() would cut a large report short when stdout is a pipe.
process.exitCode = report.issues.numErrors > 0 ? 1 : 0;
process.stdout.write(JSON.stringify(report, null, 2) + '\n');
