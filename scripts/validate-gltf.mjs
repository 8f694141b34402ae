// Validates a .glb/.gltf file with the Khronos glTF validator (npm package gltf-validator,
// installed by scripts/install-deps.sh into target/tools/node_modules).
// Usage: node scripts/validate-gltf.mjs FILE.glb
// Prints a summary and every message; exits 0 when the report has no errors, 1 when it has errors,
// 2 when the validator or the file cannot be loaded.
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import { dirname, join, basename } from "node:path";
import { fileURLToPath } from "node:url";

const here = dirname(fileURLToPath(import.meta.url));
const file = process.argv[2];
if (!file) {
  console.error("usage: node scripts/validate-gltf.mjs FILE.glb");
  process.exit(2);
}
let validator;
try {
  const require = createRequire(join(here, "..", "target", "tools", "package.json"));
  validator = require("gltf-validator");
} catch (e) {
  console.error(`validate-gltf: the gltf-validator npm package is missing (run scripts/install-deps.sh): ${e.message}`);
  process.exit(2);
}
let bytes;
try {
  bytes = new Uint8Array(readFileSync(file));
} catch (e) {
  console.error(`validate-gltf: ${file}: ${e.message}`);
  process.exit(2);
}
try {
  const report = await validator.validateBytes(bytes, { uri: basename(file), maxIssues: 200 });
  const i = report.issues;
  console.log(`${file}: ${i.numErrors} errors, ${i.numWarnings} warnings, ${i.numInfos} infos, ${i.numHints} hints (validator ${report.validatorVersion})`);
  const sev = ["error", "warning", "info", "hint"];
  for (const m of i.messages) {
    console.log(`  ${sev[m.severity] ?? m.severity} ${m.code} at ${m.pointer ?? m.offset ?? "?"}: ${m.message}`);
  }
  process.exit(i.numErrors > 0 ? 1 : 0);
} catch (e) {
  console.error(`validate-gltf: ${file}: the validator could not read the file: ${e}`);
  process.exit(2);
}
