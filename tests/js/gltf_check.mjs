// node gltf_check.mjs FILE.glb|FILE.gltf TIME...  -> JSON on stdout:
// the Khronos validator's issue counts, and what three.js's GLTFLoader makes of the file:
// bones, skinned meshes, the animation's tracks and duration, and every bone's world
// position at each TIME (seconds) after an AnimationMixer has posed it.
import { readFileSync } from "node:fs";
import validator from "gltf-validator";
import * as THREE from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";

const [file, ...times] = process.argv.slice(2);
const bytes = new Uint8Array(readFileSync(file));
const report = await validator.validateBytes(bytes);
const buffer = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
const gltf = await new Promise((resolve, reject) =>
  new GLTFLoader().parse(buffer, "", resolve, reject),
);
const bones = [];
const skinned = [];
gltf.scene.traverse((o) => {
  if (o.isBone) bones.push(o);
  if (o.isSkinnedMesh) skinned.push(o);
});
const clip = gltf.animations[0];
const mixer = new THREE.AnimationMixer(gltf.scene);
mixer.clipAction(clip).play();
const poses = times.map((t) => {
  mixer.setTime(Number(t));
  gltf.scene.updateMatrixWorld(true);
  return bones.map((b) => b.getWorldPosition(new THREE.Vector3()).toArray());
});
console.log(
  JSON.stringify({
    errors: report.issues.numErrors,
    warnings: report.issues.numWarnings,
    messages: report.issues.messages.filter((m) => m.severity <= 1).slice(0, 5),
    bones: bones.map((b) => b.name),
    skinned_meshes: skinned.length,
    skin_joints: skinned.length ? skinned[0].skeleton.bones.length : 0,
    tracks: clip.tracks.length,
    duration: clip.duration,
    poses,
  }),
);
