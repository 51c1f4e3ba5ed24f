// Validates .glb files with the Khronos glTF validator (npm package `gltf-validator`).
//
// Usage: NODE_PATH=$DIR/node_modules node gltf_validate.mjs FILE.glb...
// where $DIR is a directory in which `npm install gltf-validator` was run.
// Prints the issue counts of each file (and the error/warning messages); exits 1 if
// any file has errors, 2 if the validator cannot be loaded or a file cannot be read.

import { createRequire } from 'node:module';
import { readFileSync } from 'node:fs';
import { basename } from 'node:path';

// ESM `import` ignores NODE_PATH; CommonJS resolution honours it.
const require = createRequire(import.meta.url);
let validator;
try {
  validator = require('gltf-validator');
} catch (e) {
  console.error(`cannot load gltf-validator (set NODE_PATH to its node_modules): ${e.message}`);
  process.exit(2);
}

const files = process.argv.slice(2);
if (files.length === 0) {
  console.error('usage: node gltf_validate.mjs FILE.glb...');
  process.exit(2);
}

let failed = false;
for (const file of files) {
  let report;
  try {
    const bytes = new Uint8Array(readFileSync(file));
    report = await validator.validateBytes(bytes, { uri: basename(file), maxIssues: 100 });
  } catch (e) {
    console.error(`${file}: validator could not run: ${e}`);
    process.exit(2);
  }
  const i = report.issues;
  console.log(
    `${file}: errors=${i.numErrors} warnings=${i.numWarnings} infos=${i.numInfos} hints=${i.numHints}` +
      ` (validator ${report.validatorVersion})`,
  );
  for (const m of i.messages) {
    // Severity 0 = error, 1 = warning, 2 = info, 3 = hint.
    if (m.severity <= 2) {
      console.log(`  [${['error', 'warning', 'info'][m.severity]}] ${m.code} at ${m.pointer ?? ''}: ${m.message}`);
    }
  }
  if (i.numErrors > 0) failed = true;
}
process.exit(failed ? 1 : 0);
