// Validate GLB files with the Khronos glTF validator (npm package gltf-validator) and print
// one JSON report per file: {"file", "errors", "warnings", "infos", "messages"}.
// Usage: node tests/gltf_validate.js FILE.glb [...]
const fs = require("fs");
const validator = require("gltf-validator");

async function main(files) {
  for (const file of files) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
      maxIssues: 100,
      // no external resources: a GLB carries its buffer
      externalResourceFunction: () => Promise.reject(new Error("no external resources")),
    });
    const issues = report.issues;
    process.stdout.write(JSON.stringify({
      file,
      errors: issues.numErrors,
      warnings: issues.numWarnings,
      infos: issues.numInfos,
      messages: issues.messages.map((m) => `${m.severity} ${m.code} ${m.pointer || ""}: ${m.message}`),
    }) + "\n");
  }
}

main(process.argv.slice(2)).catch((err) => {
  process.stderr.write(String(err) + "\n");
  process.exit(1);
});
