// Runs the Khronos glTF validator (npm gltf-validator, pinned in
// package.json) on each file named and prints one JSON line per file:
// {"file","errors","warnings","infos","hints","messages":[first 20 issues]}.
// Exits 1 if any file has an error (or cannot be read), else 0.
//
//   npm ci --prefix scripts/gltf-validator
//   node scripts/gltf-validator/validate.mjs car.glb crashed.glb
import { readFile } from "node:fs/promises";
import validator from "gltf-validator";

let failed = false;
for (const file of process.argv.slice(2)) {
  try {
    const bytes = new Uint8Array(await readFile(file));
    const report = await validator.validateBytes(bytes, { maxIssues: 1000 });
    const i = report.issues;
    console.log(JSON.stringify({
      file,
      errors: i.numErrors,
      warnings: i.numWarnings,
      infos: i.numInfos,
      hints: i.numHints,
      messages: i.messages.slice(0, 20).map((m) => ({
        code: m.code, severity: m.severity, pointer: m.pointer, message: m.message,
      })),
    }));
    if (i.numErrors > 0) failed = true;
  } catch (e) {
    console.log(JSON.stringify({ file, failure: String(e) }));
    failed = true;
  }
}
process.exit(failed ? 1 : 0);
