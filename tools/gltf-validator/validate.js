#!/usr/bin/env node
// Run the Khronos glTF-Validator on one or more .glb/.gltf files and print a JSON summary:
//   {"validator": "<version>", "results": [{"file", "errors", "warnings", "infos", "hints",
//                                            "messages": [{"code", "severity", "message", "pointer"}]}]}
// Exit status: 0 when every file has no error and no warning, 1 when one has, 2 when a file
// cannot be read or the validator cannot parse it at all.
"use strict";

const fs = require("fs");
const path = require("path");
const validator = require("gltf-validator");

const SEVERITY = ["error", "warning", "info", "hint"];

async function validateFile(file) {
  const bytes = new Uint8Array(fs.readFileSync(file));
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 0,
    writeTimestamp: false,
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        fs.readFile(path.resolve(path.dirname(file), decodeURIComponent(uri)), (err, data) =>
          err ? reject(err.toString()) : resolve(new Uint8Array(data)));
      }),
  });
  const issues = report.issues;
  return {
    file,
    errors: issues.numErrors,
    warnings: issues.numWarnings,
    infos: issues.numInfos,
    hints: issues.numHints,
    messages: issues.messages.map((m) => ({
      code: m.code,
      severity: SEVERITY[m.severity] || String(m.severity),
      message: m.message,
      pointer: m.pointer,
    })),
  };
}

async function main(files) {
  if (files.length === 0) {
    process.stderr.write("usage: node validate.js FILE.glb [FILE.glb ...]\n");
    return 2;
  }
  const results = [];
  let status = 0;
  for (const file of files) {
    try {
      const r = await validateFile(file);
      if (r.errors > 0 || r.warnings > 0) status = Math.max(status, 1);
      results.push(r);
    } catch (err) {
      status = 2;
      results.push({ file, failure: String(err && err.message ? err.message : err) });
    }
  }
  process.stdout.write(JSON.stringify({ validator: validator.version(), results }, null, 1) + "\n");
  return status;
}

main(process.argv.slice(2)).then((code) => { process.exitCode = code; });
