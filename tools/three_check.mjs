// Load a glTF with three.js's GLTFLoader in node and report what it built.
//
//     node tools/three_check.mjs THREE_DIR FILE.glb OUT [--turn BONE ...] [--all-bones] [--end]
//
// THREE_DIR is a folder holding node_modules/three (`npm install --prefix DIR three`,
// outside the repository: three.js is a consumer to check, not a dependency).  A manual
// check and the three.js half of benchmarks/gltf_consumers.py, not CI.
//
// Node has no DOM: `self` and `window` are the global object, and `createImageBitmap`
// is a stub that reads the image's size from its PNG or JPEG header instead of decoding
// its pixels (a texture whose bytes are not a PNG or JPEG comes out 0 x 0, so a broken
// image still shows).  GLTFLoader then loads embedded images through its
// ImageBitmapLoader (fetch of a blob: URL) as a browser does.
//
// Writes OUT.json (SkinnedMesh count, skeleton bone names, parents and roots, bone world
// positions and X and Y axes, materials with their base colour map, what the loader
// logged as warnings and errors)
// and OUT.bin: float32 (V, 3) arrays named in OUT.json's "arrays", in the file's vertex
// order (primitives in order), world coordinates: "position" (POSITION), "rest" (the
// skinned vertex, SkinnedMesh.applyBoneTransform, at rest), "turn:BONE" (after turning
// that bone 45 degrees about its local X axis), "end" (the first animation at its end).

import fs from "node:fs";
import path from "node:path";
import { pathToFileURL } from "node:url";

const args = process.argv.slice(2);
const files = [];
const turn = [];
let allBones = false;
let end = false;
for (let i = 0; i < args.length; i++) {
  if (args[i] === "--turn") turn.push(args[++i]);
  else if (args[i] === "--all-bones") allBones = true;
  else if (args[i] === "--end") end = true;
  else files.push(args[i]);
}
if (files.length !== 3 || turn.includes(undefined)) {
  console.error("usage: node tools/three_check.mjs THREE_DIR FILE.glb OUT [--turn BONE ...] " +
                "[--all-bones] [--end]");
  process.exit(2);
}
const [threeDir, file, out] = files;

globalThis.self = globalThis;
globalThis.window = globalThis;

function imageSize(bytes) {
  const b = bytes;
  if (b.length > 24 && b[0] === 0x89 && b[1] === 0x50 && b[2] === 0x4e && b[3] === 0x47) {
    const dv = new DataView(b.buffer, b.byteOffset);
    return [dv.getUint32(16), dv.getUint32(20)];
  }
  if (b.length > 4 && b[0] === 0xff && b[1] === 0xd8) {
    let i = 2;
    while (i + 9 < b.length && b[i] === 0xff) {
      const marker = b[i + 1];
      const len = (b[i + 2] << 8) | b[i + 3];
      if (marker >= 0xc0 && marker <= 0xcf && ![0xc4, 0xc8, 0xcc].includes(marker)) {
        return [(b[i + 7] << 8) | b[i + 8], (b[i + 5] << 8) | b[i + 6]];
      }
      i += 2 + len;
    }
  }
  return [0, 0];
}

globalThis.createImageBitmap = async (blob) => {
  const bytes = new Uint8Array(await blob.arrayBuffer());
  const [width, height] = imageSize(bytes);
  return { width, height, byteLength: bytes.length, close() {} };
};

const logged = [];
for (const level of ["warn", "error"]) {
  const original = console[level].bind(console);
  console[level] = (...parts) => {
    logged.push(`${level}: ${parts.map(String).join(" ")}`);
    original(...parts);
  };
}

const root = path.resolve(threeDir, "node_modules", "three");
const THREE = await import(pathToFileURL(path.join(root, "build", "three.module.js")).href);
const { GLTFLoader } = await import(
  pathToFileURL(path.join(root, "examples", "jsm", "loaders", "GLTFLoader.js")).href);

const raw = fs.readFileSync(file);
const buffer = raw.buffer.slice(raw.byteOffset, raw.byteOffset + raw.byteLength);
const gltf = await new Promise((resolve, reject) => {
  new GLTFLoader().parse(buffer, path.dirname(path.resolve(file)) + "/", resolve, reject);
});
const scene = gltf.scene;
scene.updateMatrixWorld(true);

const skinned = [];
scene.traverse((o) => { if (o.isSkinnedMesh) skinned.push(o); });
const skeletons = [...new Set(skinned.map((m) => m.skeleton))];
const bones = skeletons.length ? skeletons[0].bones : [];
const boneSet = new Set(bones);
const info = {
  file, three: THREE.REVISION, skinned_meshes: skinned.length, skeletons: skeletons.length,
  bones: bones.map((b) => b.name),
  bone_parents: bones.map((b) => (boneSet.has(b.parent) ? b.parent.name : null)),
  roots: bones.filter((b) => !boneSet.has(b.parent)).map((b) => b.name),
  bone_world: bones.map((b) => b.getWorldPosition(new THREE.Vector3()).toArray()),
  bone_x: bones.map((b) => new THREE.Vector3(1, 0, 0).transformDirection(b.matrixWorld).toArray()),
  bone_y: bones.map((b) => new THREE.Vector3(0, 1, 0).transformDirection(b.matrixWorld).toArray()),
  materials: skinned.map((m) => {
    const mat = Array.isArray(m.material) ? m.material[0] : m.material;
    return { name: mat.name, type: mat.type, map: !!mat.map,
             map_size: mat.map ? [mat.map.image?.width ?? 0, mat.map.image?.height ?? 0] : null };
  }),
  vertices: skinned.map((m) => m.geometry.attributes.position.count),
  uvs: skinned.map((m) => !!m.geometry.attributes.uv),
  animations: gltf.animations.map((a) => ({ name: a.name, duration: a.duration,
                                            tracks: a.tracks.length })),
  arrays: [],
};

const chunks = [];
let offset = 0;
function record(name, fn) {
  const n = skinned.reduce((s, m) => s + m.geometry.attributes.position.count, 0);
  const data = new Float32Array(3 * n);
  const v = new THREE.Vector3();
  let k = 0;
  for (const m of skinned) {
    const pos = m.geometry.attributes.position;
    for (let i = 0; i < pos.count; i++, k++) {
      v.fromBufferAttribute(pos, i);
      fn(m, i, v);
      data[3 * k] = v.x; data[3 * k + 1] = v.y; data[3 * k + 2] = v.z;
    }
  }
  info.arrays.push({ name, offset, count: n });
  chunks.push(Buffer.from(data.buffer));
  offset += data.byteLength;
}
const skin = (m, i, v) => { m.applyBoneTransform(i, v); v.applyMatrix4(m.matrixWorld); };

if (skinned.length) {
  record("position", (m, i, v) => v.applyMatrix4(m.matrixWorld));
  record("rest", skin);
  const names = allBones ? bones.filter((b) => boneSet.has(b.parent)).map((b) => b.name) : turn;
  const q45 = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(1, 0, 0), Math.PI / 4);
  for (const name of names) {
    const bone = bones.find((b) => b.name === name);
    if (!bone) { (info.missing_bones ??= []).push(name); continue; }
    const saved = bone.quaternion.clone();
    bone.quaternion.multiply(q45);
    scene.updateMatrixWorld(true);
    record("turn:" + name, skin);
    bone.quaternion.copy(saved);
    scene.updateMatrixWorld(true);
  }
  if (end && gltf.animations.length) {
    const mixer = new THREE.AnimationMixer(scene);
    const clip = gltf.animations[0];
    const action = mixer.clipAction(clip);
    action.setLoop(THREE.LoopOnce, 1);
    action.clampWhenFinished = true;
    action.play();
    mixer.setTime(clip.duration);
    scene.updateMatrixWorld(true);
    record("end", skin);
  }
}
info.logged = logged;
fs.writeFileSync(out + ".bin", Buffer.concat(chunks));
fs.writeFileSync(out + ".json", JSON.stringify(info));
console.log(`THREE_CHECK ${out}.json`);
