// node tools/node/validate_gltf.mjs FILE.glb|FILE.gltf [NODE_MODULES_DIR]
// Runs the Khronos glTF validator (npm gltf-validator, installed by scripts/setup.sh into .cache/node) and
// prints its report summary as one JSON line; exit code 0 when the file has no errors, 1 with errors, 2 when
// the file or the validator cannot be read.
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import { dirname, resolve } from "node:path";
import { fileURLToPath } from "node:url";

const file = process.argv[2];
const modules = process.argv[3] ?? resolve(dirname(fileURLToPath(import.meta.url)), "../../.cache/node/node_modules");
if (!file) {
  console.error("usage: validate_gltf.mjs FILE [NODE_MODULES_DIR]");
  process.exit(2);
}
let validator;
try {
  validator = createRequire(resolve(modules, "noop.js"))("gltf-validator");
} catch (e) {
  console.error(`validate_gltf: cannot load gltf-validator from ${modules} (run scripts/setup.sh): ${e.message}`);
  process.exit(2);
}
let bytes;
try {
  bytes = new Uint8Array(readFileSync(file));
} catch (e) {
  console.error(`validate_gltf: cannot read ${file}: ${e.message}`);
  process.exit(2);
}
const report = await validator.validateBytes(bytes, { maxIssues: 100 });
const issues = report.issues;
console.log(JSON.stringify({
  file,
  errors: issues.numErrors,
  warnings: issues.numWarnings,
  infos: issues.numInfos,
  messages: issues.messages.filter((m) => m.severity <= 1).map((m) => `${m.code} ${m.pointer ?? ""}: ${m.message}`),
}));
process.exit(issues.numErrors > 0 ? 1 : 0);
