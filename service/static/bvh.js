// A small BVH reader for the browser: parseBVH(text) and forwardKinematics(bvh).
// No dependencies; exposed as window.StylizeBVH so other front-ends can reuse it.
"use strict";

(() => {
  // Parses BVH text into {joints: [{name, parent, offset, channels, endSite}], frames,
  // frameTime, data (Float64Array, frames x channels)}. Throws Error with a readable message.
  function parseBVH(text) {
    const tokens = text.replace(/[{}]/g, " $& ").split(/\s+/).filter(Boolean);
    let pos = 0;
    const next = () => {
      if (pos >= tokens.length) throw new Error("the file ends too early");
      return tokens[pos++];
    };
    const expect = (word) => {
      const token = next();
      if (token !== word) throw new Error(`expected "${word}" but found "${token}"`);
    };
    const number = () => {
      const token = next();
      const value = Number(token);
      if (!Number.isFinite(value)) throw new Error(`"${token}" is not a finite number`);
      return value;
    };

    const joints = [];
    const parseJoint = (parent) => {
      const joint = { name: next(), parent, offset: [0, 0, 0], channels: [], endSite: null };
      const index = joints.push(joint) - 1;
      expect("{");
      for (;;) {
        const token = next();
        if (token === "}") break;
        if (token === "OFFSET") {
          joint.offset = [number(), number(), number()];
        } else if (token === "CHANNELS") {
          const count = number();
          for (let c = 0; c < count; c++) {
            const channel = next();
            if (!/^[XYZ](position|rotation)$/.test(channel)) {
              throw new Error(`unknown channel "${channel}" in joint ${joint.name}`);
            }
            joint.channels.push(channel);
          }
        } else if (token === "JOINT") {
          parseJoint(index);
        } else if (token === "End") {
          expect("Site");
          expect("{");
          expect("OFFSET");
          joint.endSite = [number(), number(), number()];
          expect("}");
        } else {
          throw new Error(`unexpected "${token}" in joint ${joint.name}`);
        }
      }
    };

    expect("HIERARCHY");
    expect("ROOT");
    parseJoint(-1);
    expect("MOTION");
    expect("Frames:");
    const frames = number();
    expect("Frame");
    expect("Time:");
    const frameTime = number();
    if (!Number.isInteger(frames) || frames < 1) throw new Error("the file has no frames");
    if (!(frameTime > 0)) throw new Error("Frame Time must be positive");

    const channelCount = joints.reduce((sum, j) => sum + j.channels.length, 0);
    const total = frames * channelCount;
    if (total > 50e6) throw new Error("the file is too large to preview");
    if (tokens.length - pos < total) {
      throw new Error(`${frames} frames of ${channelCount} channels need ${total} values, ` +
        `the file has ${tokens.length - pos}`);
    }
    const data = new Float64Array(total);
    for (let k = 0; k < total; k++) data[k] = number();
    return { joints, frames, frameTime, channelCount, data };
  }

  // 3x3 row-major rotation matrices.
  function axisRotation(axis, degrees) {
    const a = (degrees * Math.PI) / 180;
    const c = Math.cos(a);
    const s = Math.sin(a);
    if (axis === "X") return [1, 0, 0, 0, c, -s, 0, s, c];
    if (axis === "Y") return [c, 0, s, 0, 1, 0, -s, 0, c];
    return [c, -s, 0, s, c, 0, 0, 0, 1];
  }

  function matMul(a, b) {
    const out = new Array(9);
    for (let r = 0; r < 3; r++) {
      for (let c = 0; c < 3; c++) {
        out[r * 3 + c] = a[r * 3] * b[c] + a[r * 3 + 1] * b[3 + c] + a[r * 3 + 2] * b[6 + c];
      }
    }
    return out;
  }

  function matVec(m, v) {
    return [
      m[0] * v[0] + m[1] * v[1] + m[2] * v[2],
      m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
      m[6] * v[0] + m[7] * v[1] + m[8] * v[2],
    ];
  }

  // World positions of every joint and End Site at every frame, the bones between them, and
  // the bounding box over the whole clip. Rotation channels compose in file order
  // (R = R_first * R_second * R_third); position channels replace the joint's OFFSET.
  function forwardKinematics(bvh) {
    const J = bvh.joints.length;
    const endSites = [];
    bvh.joints.forEach((joint, j) => joint.endSite && endSites.push(j));
    const P = J + endSites.length;
    const points = new Float32Array(bvh.frames * P * 3);
    const bones = [];
    bvh.joints.forEach((joint, j) => joint.parent >= 0 && bones.push([joint.parent, j]));
    endSites.forEach((j, e) => bones.push([j, J + e]));

    const min = [Infinity, Infinity, Infinity];
    const max = [-Infinity, -Infinity, -Infinity];
    const globalR = new Array(J);
    const globalP = new Array(J);
    for (let f = 0; f < bvh.frames; f++) {
      let k = f * bvh.channelCount;
      const out = f * P * 3;
      for (let j = 0; j < J; j++) {
        const joint = bvh.joints[j];
        const translation = joint.offset.slice();
        let rotation = [1, 0, 0, 0, 1, 0, 0, 0, 1];
        for (const channel of joint.channels) {
          const value = bvh.data[k++];
          const axis = channel[0];
          if (channel.endsWith("position")) translation["XYZ".indexOf(axis)] = value;
          else rotation = matMul(rotation, axisRotation(axis, value));
        }
        if (joint.parent < 0) {
          globalR[j] = rotation;
          globalP[j] = translation;
        } else {
          const p = joint.parent;
          const moved = matVec(globalR[p], translation);
          globalP[j] = [globalP[p][0] + moved[0], globalP[p][1] + moved[1], globalP[p][2] + moved[2]];
          globalR[j] = matMul(globalR[p], rotation);
        }
        points.set(globalP[j], out + j * 3);
      }
      endSites.forEach((j, e) => {
        const moved = matVec(globalR[j], bvh.joints[j].endSite);
        const g = globalP[j];
        points.set([g[0] + moved[0], g[1] + moved[1], g[2] + moved[2]], out + (J + e) * 3);
      });
      for (let q = 0; q < P; q++) {
        for (let a = 0; a < 3; a++) {
          const v = points[out + q * 3 + a];
          if (v < min[a]) min[a] = v;
          if (v > max[a]) max[a] = v;
        }
      }
    }
    return { points, P, bones, frames: bvh.frames, frameTime: bvh.frameTime, min, max };
  }

  window.StylizeBVH = { parseBVH, forwardKinematics };
})();
