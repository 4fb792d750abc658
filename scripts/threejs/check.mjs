// Loads every .gltf / .glb in a folder with three.js's GLTFLoader in Node and checks what
// three makes of it against what Sinew's tests expect of the same case
// (crates/sinew-gltf/tests/valid_cases.rs). Run through scripts/check-threejs.
//
// Usage: node check.mjs [--known-ok] DIR
// Prints one row per file and exits 1 if any file fails to load or misses an expectation.
// With --known-ok, a case listed in KNOWN that fails with its listed message is reported as a
// known three.js limitation and does not fail the run (anything else still does, and so does
// a KNOWN case that now loads, so the list cannot go stale).
//
// Node has no DOM. The only stub installed is `ProgressEvent` (three's FileLoader builds one
// while it streams a fetched buffer, here the base64 data URI of a .gltf), and only where Node
// lacks it. No case has an image, so no image stub (`Image`, `createImageBitmap`, `document`)
// is installed: a loader that reached for one would fail, and the row would say so.

import { readFileSync, readdirSync } from 'node:fs';
import { join, basename, extname } from 'node:path';
import { pathToFileURL } from 'node:url';
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';

const stubs = [];
if (typeof globalThis.ProgressEvent === 'undefined') {
	globalThis.ProgressEvent = class ProgressEvent extends Event {
		constructor(type, init = {}) {
			super(type);
			this.lengthComputable = !!init.lengthComputable;
			this.loaded = init.loaded ?? 0;
			this.total = init.total ?? 0;
		}
	};
	stubs.push('ProgressEvent');
}

const args = process.argv.slice(2);
const knownOk = args[0] === '--known-ok';
const dir = knownOk ? args[1] : args[0];
if (!dir) {
	console.error('usage: node check.mjs [--known-ok] DIR');
	process.exit(2);
}

// Valid cases three.js refuses, with the error it gives (checked against the file stem).
const KNOWN = {
	// GLTFParser.loadTexture reads json.images[textureDef.source] without checking that
	// `source` is there (mrdoob/three.js#24846, closed); the whole file fails to load.
	texture: /Cannot read properties of undefined/,
};

const EPS = 1e-5;
const near = (a, b) => a.length === b.length && a.every((x, i) => Math.abs(x - b[i]) < EPS);

// What Sinew checks of each case, in three's terms. Every case has one clip (1 s) turning
// node "tip" from identity to 90 degrees about z; at t = 0.5 it is 45 degrees.
const half = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(0, 0, 1), Math.PI / 4);
const common = (g) => {
	const errs = [];
	if (g.animations.length !== 1) errs.push(`clips ${g.animations.length} != 1`);
	const clip = g.animations[0];
	if (clip) {
		if (Math.abs(clip.duration - 1) > EPS) errs.push(`duration ${clip.duration} != 1`);
		const names = clip.tracks.map((t) => t.name).join(',');
		if (names !== 'tip.quaternion') errs.push(`tracks [${names}] != [tip.quaternion]`);
		const root = g.scenes.find((s) => s.getObjectByName('tip'));
		if (!root) errs.push('no scene holds node "tip"');
		else {
			const mixer = new THREE.AnimationMixer(root);
			mixer.clipAction(clip).play();
			mixer.update(0.5);
			const q = root.getObjectByName('tip').quaternion;
			if (!near(q.toArray(), half.toArray())) errs.push(`tip at 0.5 s ${q.toArray()} != 45 deg about z`);
		}
	}
	return errs;
};
const sceneCounts = (errs, scene, nodes, meshes) => {
	const c = counts(scene);
	if (c.nodes !== nodes || c.meshes !== meshes) {
		errs.push(`default scene ${c.nodes} nodes / ${c.meshes} meshes != ${nodes} / ${meshes}`);
	}
};
const firstMesh = (g) => {
	let m = null;
	for (const s of g.scenes) s.traverse((o) => { if (o.isMesh && !m) m = o; });
	return m;
};
const EXPECT = {
	zeros(g, errs) {
		sceneCounts(errs, g.scene, 3, 1);
		const m = firstMesh(g);
		const t = m?.geometry.morphAttributes.position ?? [];
		if (t.length !== 2) errs.push(`morph targets ${t.length} != 2`);
		else {
			// three keeps glTF targets relative (morphTargetsRelative): the values are deltas.
			if (!near(Array.from(t[0].array), [0, 0, 0, 0, 0, 0, 0, 0, 0])) errs.push(`target 0 ${Array.from(t[0].array)}`);
			if (!near(Array.from(t[1].array), [0, 0, 0, 0, 0, 0, 1, 0, 0])) errs.push(`target 1 ${Array.from(t[1].array)}`);
		}
		if (!near(m?.morphTargetInfluences ?? [], [0.5, 1])) errs.push(`weights ${m?.morphTargetInfluences}`);
	},
	texture(g, errs) {
		sceneCounts(errs, g.scene, 3, 1);
		const map = firstMesh(g)?.material?.map;
		if (map) errs.push('material has a map although the texture has no source');
	},
	scene(g, errs) {
		sceneCounts(errs, g.scene, 0, 0);
		if (g.scenes.length !== 2) errs.push(`scenes ${g.scenes.length} != 2`);
		else {
			const c = counts(g.scenes[1]);
			if (c.nodes !== 3 || c.meshes !== 1) errs.push(`scene 1 ${c.nodes} nodes / ${c.meshes} meshes != 3 / 1`);
		}
	},
	pointer(g, errs) {
		// The KHR_animation_pointer channel has no target.node: the track list (checked in
		// `common`) must hold only the node channel.
		sceneCounts(errs, g.scene, 3, 1);
	},
	floats(g, errs) {
		sceneCounts(errs, g.scene, 3, 1);
		const idx = firstMesh(g)?.geometry.index;
		if (!idx || !near(Array.from(idx.array), [0, 1, 2])) errs.push(`indices ${idx && Array.from(idx.array)}`);
		const tip = g.scene.getObjectByName('tip');
		if (tip?.parent?.name !== 'root') errs.push(`tip's parent ${tip?.parent?.name} != root`);
	},
	placeholder(g, errs) {
		sceneCounts(errs, g.scene, 3, 1);
	},
};

function counts(root) {
	let nodes = 0;
	let meshes = 0;
	root.traverse((o) => {
		if (o === root) return;
		nodes += 1;
		if (o.isMesh) meshes += 1;
	});
	return { nodes, meshes };
}

function parse(path) {
	const bytes = readFileSync(path);
	const data = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
	const loader = new GLTFLoader();
	return new Promise((resolve, reject) => {
		const timer = setTimeout(() => reject(new Error('timed out after 10 s')), 10000);
		try {
			loader.parse(
				data,
				pathToFileURL(dir).href + '/',
				(g) => { clearTimeout(timer); resolve(g); },
				(e) => { clearTimeout(timer); reject(e); },
			);
		} catch (e) {
			clearTimeout(timer);
			reject(e);
		}
	});
}

const files = readdirSync(dir)
	.filter((f) => ['.gltf', '.glb'].includes(extname(f)))
	.sort();
if (files.length === 0) {
	console.error(`no .gltf/.glb files in ${dir}`);
	process.exit(2);
}

console.log(`three.js r${THREE.REVISION} (GLTFLoader), Node ${process.version}; stubbed: ${stubs.join(', ') || 'nothing'}`);
console.log('| file | three.js | scenes | nodes | meshes | clips | duration | tracks | expectations | three.js warnings |');
console.log('|---|---|---|---|---|---|---|---|---|---|');
let failed = 0;
for (const f of files) {
	const warnings = [];
	const warn = console.warn;
	console.warn = (...a) => warnings.push(a.map(String).join(' '));
	let row;
	try {
		const g = await parse(join(dir, f));
		const c = counts(g.scene);
		const clip = g.animations[0];
		const errs = common(g);
		const expect = EXPECT[basename(f, extname(f))];
		if (expect) expect(g, errs);
		else errs.push('no expectations for this case');
		if (knownOk && KNOWN[basename(f, extname(f))]) errs.push('listed in KNOWN but now loads: update KNOWN and docs/bad-input.md');
		if (errs.length) failed += 1;
		row = [f, 'loaded', g.scenes.length, c.nodes, c.meshes, g.animations.length,
			clip ? clip.duration.toFixed(3) : '-',
			clip ? clip.tracks.map((t) => t.name).join(', ') : '-',
			errs.length ? `FAIL: ${errs.join('; ')}` : 'ok'];
	} catch (e) {
		const msg = e && e.message ? e.message : String(e);
		const known = KNOWN[basename(f, extname(f))];
		const tolerated = knownOk && known && known.test(msg);
		if (!tolerated) failed += 1;
		row = [f, `FAILED: ${msg}`, '-', '-', '-', '-', '-', '-',
			known && known.test(msg) ? 'known three.js limitation' : '-'];
	} finally {
		console.warn = warn;
	}
	row.push(warnings.join(' / ').replaceAll('|', '\\|') || '-');
	console.log(`| ${row.join(' | ')} |`);
}
const bad = files.length - failed;
console.log(knownOk
	? `${failed} of ${files.length} files failed beyond the known three.js limitations`
	: `${bad} of ${files.length} files loaded and met the expectations`);
process.exit(failed ? 1 : 0);
