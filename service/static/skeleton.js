// Draws one frame of a skeleton (forward kinematics of a BVH, static/bvh.js) on a canvas,
// seen through a shared orthographic camera, over a ground grid.
import { fitCanvas } from "./dom.js";

// The camera that fits the bounding box of all the given clips, over their whole length.
export function fitCamera(fks, yaw, pitch) {
  const min = [0, 1, 2].map((a) => Math.min(...fks.map((fk) => fk.min[a])));
  const max = [0, 1, 2].map((a) => Math.max(...fks.map((fk) => fk.max[a])));
  const center = [0, 1, 2].map((a) => (min[a] + max[a]) / 2);
  const radius = Math.max(1e-6, Math.hypot(max[0] - min[0], max[1] - min[1], max[2] - min[2]) / 2);
  return { min, max, center, radius, yaw, pitch };
}

// Orthographic projection: turn around Y (yaw), tilt around X (pitch); Y is up.
function projector(cam, width, height) {
  const scale = (Math.min(width, height) * 0.46) / cam.radius;
  const cy = Math.cos(cam.yaw), sy = Math.sin(cam.yaw);
  const cp = Math.cos(cam.pitch), sp = Math.sin(cam.pitch);
  return (x, y, z) => {
    x -= cam.center[0];
    y -= cam.center[1];
    z -= cam.center[2];
    const x1 = cy * x + sy * z;
    const z1 = -sy * x + cy * z;
    const y2 = cp * y - sp * z1;
    return [width / 2 + scale * x1, height / 2 - scale * y2];
  };
}

// The ground grid at the lowest point of the clips.
function drawGround(ctx, cam, project, ratio) {
  ctx.strokeStyle = "#e1e4ec";
  ctx.lineWidth = ratio;
  const pad = cam.radius * 0.2;
  const [x0, x1] = [cam.min[0] - pad, cam.max[0] + pad];
  const [z0, z1] = [cam.min[2] - pad, cam.max[2] + pad];
  const ground = cam.min[1];
  const lines = 8;
  ctx.beginPath();
  for (let i = 0; i <= lines; i++) {
    const x = x0 + ((x1 - x0) * i) / lines;
    const z = z0 + ((z1 - z0) * i) / lines;
    ctx.moveTo(...project(x, ground, z0));
    ctx.lineTo(...project(x, ground, z1));
    ctx.moveTo(...project(x0, ground, z));
    ctx.lineTo(...project(x1, ground, z));
  }
  ctx.stroke();
}

// motion: {fk} or null (then a "no motion yet" note); cam: from fitCamera.
export function drawSkeleton(canvas, motion, frame, color, cam) {
  const [width, height, ratio] = fitCanvas(canvas);
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, width, height);
  if (!motion) {
    ctx.fillStyle = "#8a90a2";
    ctx.font = `${14 * ratio}px system-ui, sans-serif`;
    ctx.textAlign = "center";
    ctx.fillText("no motion yet", width / 2, height / 2);
    return;
  }
  const project = projector(cam, width, height);
  drawGround(ctx, cam, project, ratio);

  const fk = motion.fk;
  const f = Math.min(frame, fk.frames - 1);
  const base = f * fk.P * 3;
  const screen = [];
  for (let q = 0; q < fk.P; q++) {
    const i = base + q * 3;
    screen.push(project(fk.points[i], fk.points[i + 1], fk.points[i + 2]));
  }
  ctx.strokeStyle = color;
  ctx.lineWidth = 3 * ratio;
  ctx.lineCap = "round";
  ctx.beginPath();
  for (const [a, b] of fk.bones) {
    ctx.moveTo(...screen[a]);
    ctx.lineTo(...screen[b]);
  }
  ctx.stroke();
  ctx.fillStyle = "#1d2230";
  for (const [sx, sy] of screen) {
    ctx.beginPath();
    ctx.arc(sx, sy, 2.5 * ratio, 0, 2 * Math.PI);
    ctx.fill();
  }
  ctx.fillStyle = "#5b6275";
  ctx.font = `${12 * ratio}px system-ui, sans-serif`;
  ctx.textAlign = "left";
  ctx.fillText(`frame ${f + 1} / ${fk.frames}`, 8 * ratio, 18 * ratio);
}
