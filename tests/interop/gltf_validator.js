// The Khronos glTF validator as a test client: node gltf_validator.js MODULE_DIR OUT.json FILE...
// MODULE_DIR is a node_modules folder holding gltf-validator; OUT.json gets, per file, its report's
// issue counts and messages ({"numErrors", "numWarnings", "messages": [...]}, the report's own fields).
"use strict";
const fs = require("fs");
const path = require("path");
const [moduleDir, outFile, ...files] = process.argv.slice(2);
const validator = require(path.join(moduleDir, "gltf-validator"));

async function check(file) {
  const folder = path.dirname(file);
  const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
    uri: path.basename(file),
    maxIssues: 100,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        fs.readFile(path.join(folder, decodeURIComponent(uri)), (err, data) =>
          err ? reject(err.toString()) : resolve(new Uint8Array(data)));
      }),
  });
  return {
    numErrors: report.issues.numErrors,
    numWarnings: report.issues.numWarnings,
    numInfos: report.issues.numInfos,
    numHints: report.issues.numHints,
    messages: report.issues.messages.map((m) => `${m.severity} ${m.code} ${m.pointer || ""}: ${m.message}`),
    info: report.info,
  };
}

(async () => {
  const out = {};
  for (const f of files) out[f] = await check(f);
  fs.writeFileSync(outFile, JSON.stringify(out));
})().catch((e) => {
  console.error(String(e && e.stack ? e.stack : e));
  process.exit(1);
});
