#!/usr/bin/env node
// Validates a glTF 2.0 file (.glb or .gltf) with the Khronos glTF validator (npm package
// gltf-validator, installed by scripts/setup.sh) and prints its report as JSON on stdout.
//
//   node scripts/validate_gltf.js FILE [--validator DIR]
//
// DIR is the validator package folder; default $SABIOM_GLTF_VALIDATOR, else
// ${XDG_CACHE_HOME:-~/.cache}/sabiom/npm/node_modules/gltf-validator.
// Exit status: 0 without errors (warnings, infos and hints are allowed), 1 when the report has
// errors, 2 when the file or the validator cannot be loaded or the arguments are wrong.
'use strict';

const fs = require('fs');
const os = require('os');
const path = require('path');

function usage(message) {
  if (message) console.error('validate_gltf: ' + message);
  console.error('usage: node scripts/validate_gltf.js FILE [--validator DIR]');
  process.exit(2);
}

const args = process.argv.slice(2);
let file = null;
let validatorDir = process.env.SABIOM_GLTF_VALIDATOR || '';
for (let i = 0; i < args.length; ++i) {
  if (args[i] === '--validator') {
    if (i + 1 >= args.length) usage('--validator needs a folder');
    validatorDir = args[++i];
  } else if (file === null) {
    file = args[i];
  } else {
    usage('unexpected argument ' + args[i]);
  }
}
if (file === null) usage('no file given');
if (!validatorDir) {
  const cache = process.env.XDG_CACHE_HOME || path.join(os.homedir(), '.cache');
  validatorDir = path.join(cache, 'sabiom', 'npm', 'node_modules', 'gltf-validator');
}

let validator;
try {
  validator = require(path.resolve(validatorDir));
} catch (e) {
  console.error('validate_gltf: cannot load the glTF validator from ' + validatorDir +
                ' (run scripts/setup.sh install): ' + e.message);
  process.exit(2);
}

let bytes;
try {
  bytes = fs.readFileSync(file);
} catch (e) {
  console.error('validate_gltf: cannot read ' + file + ': ' + e.message);
  process.exit(2);
}

const fullpath = path.resolve(file);
validator
    .validateBytes(new Uint8Array(bytes), {
      uri: path.basename(file),
      maxIssues: 0,  // no limit
      externalResourceFunction: (uri) => new Promise((resolve, reject) => {
        const p = path.resolve(path.dirname(fullpath), decodeURIComponent(uri));
        fs.readFile(p, (err, data) => (err ? reject(err.toString()) : resolve(data)));
      }),
    })
    .then((report) => {
      console.log(JSON.stringify(report, null, 2));
      const errors = report.issues ? report.issues.numErrors : 1;
      if (errors > 0) {
        console.error('validate_gltf: ' + file + ': ' + errors + ' error(s)');
        process.exit(1);
      }
      process.exit(0);
    }, (error) => {
      console.error('validate_gltf: ' + file + ': the validator could not read it: ' + error);
      process.exit(2);
    });
