// gltf-validate.js FILE.gltf - the Khronos glTF Validator (npm package
// gltf-validator, pinned in package.json) on one asset and the files it
// names, resolved beside it.  Prints "errors N", "warnings N", "infos N",
// "hints N" and then one line per message ("severity code pointer: text");
// exits 0 when the report could be made, 1 when it could not.
'use strict';
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');

const file = process.argv[2];
if (!file || process.argv.length > 3) {
	process.stderr.write('usage: gltf-validate.js file.gltf\n');
	process.exit(2);
}
const dir = path.dirname(file);
const severity = ['error', 'warning', 'info', 'hint'];

validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {
	uri: path.basename(file),
	maxIssues: 0,
	externalResourceFunction: (uri) => new Promise((resolve, reject) => {
		fs.readFile(path.join(dir, decodeURIComponent(uri)), (err, data) =>
			err ? reject(err.toString()) : resolve(new Uint8Array(data)));
	}),
}).then((report) => {
	const i = report.issues;
	console.log(`errors ${i.numErrors}\nwarnings ${i.numWarnings}\ninfos ${i.numInfos}\nhints ${i.numHints}`);
	for (const m of i.messages)
		console.log(`${severity[m.severity]} ${m.code} ${m.pointer || ''}: ${m.message}`);
}, (err) => {
	process.stderr.write(`gltf-validate.js: ${file}: ${err}\n`);
	process.exit(1);
});
