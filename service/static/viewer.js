// The skeleton player: the content and the result side by side on one clock and one camera,
// with play / pause, a frame scrubber, drag-to-turn and the result's download link.
import { $ } from "./dom.js";
import { drawSkeleton, fitCamera } from "./skeleton.js";

const { parseBVH, forwardKinematics } = window.StylizeBVH; // static/bvh.js, a classic script

export const view = {
  content: null, // {bvh, fk, name, text}
  result: null, // {bvh, fk, name, text}
  variations: [], // [{bvh, fk, name, text}], drawn side by side
  yaw: 0.6,
  pitch: 0.25,
  playing: true,
  time: 0,
};

function describe(bvh) {
  const fps = Math.round(100 / bvh.frameTime) / 100; // 120, 29.97, ...
  const seconds = bvh.frames * bvh.frameTime;
  return `(${bvh.joints.length} joints, ${bvh.frames} frames, ${fps} fps, ${seconds.toFixed(2)} s)`;
}

function shown() {
  return [view.content, view.result, ...view.variations].filter(Boolean);
}

// The clip that sets the timeline: the longer of the two.
function master() {
  const clips = shown();
  if (!clips.length) return null;
  return clips.reduce((a, b) => (b.fk.frames * b.fk.frameTime > a.fk.frames * a.fk.frameTime ? b : a));
}

function frameAt(motion, time) {
  return motion ? Math.min(motion.fk.frames - 1, Math.floor(time / motion.fk.frameTime + 1e-6)) : 0;
}

// Moves the clock on by `seconds` while playing, looping over the longer clip.
export function advance(seconds) {
  const m = master();
  if (m && view.playing) view.time = (view.time + seconds) % (m.fk.frames * m.fk.frameTime);
}

export function renderSkeletons() {
  const cam = fitCamera(shown().map((m) => m.fk), view.yaw, view.pitch);
  drawSkeleton($("content-canvas"), view.content, frameAt(view.content, view.time), "#2f6fdf", cam);
  drawSkeleton($("result-canvas"), view.result, frameAt(view.result, view.time), "#e0722b", cam);
  const canvases = $("variations-grid").querySelectorAll("canvas");
  view.variations.forEach((motion, k) => {
    if (canvases[k]) drawSkeleton(canvases[k], motion, frameAt(motion, view.time), "#3a9d5d", cam);
  });
  const m = master();
  if (m) {
    const scrub = $("scrub");
    scrub.max = String(m.fk.frames - 1);
    if (document.activeElement !== scrub || view.playing) scrub.value = String(frameAt(m, view.time));
    $("time").textContent = `${view.time.toFixed(2)} s`;
  } else {
    view.time = 0;
    $("time").textContent = "";
  }
}

export function setPlaying(playing) {
  view.playing = playing;
  $("play").textContent = playing ? "Pause" : "Play";
}

// slot: "content" or "result"; throws when the page cannot read the BVH.
export function showMotion(slot, text, name) {
  const bvh = parseBVH(text);
  view[slot] = { bvh, fk: forwardKinematics(bvh), name, text };
  $(`${slot}-info`).textContent = describe(bvh);
  $("preview-section").hidden = false;
}

// Several results (the variations), each on its own canvas on the shared clock and camera.
export function showVariations(files) {
  const grid = $("variations-grid");
  grid.replaceChildren();
  view.variations = files.map(({ name, text }) => {
    const bvh = parseBVH(text);
    const figure = document.createElement("figure");
    const canvas = document.createElement("canvas");
    canvas.className = "skeleton-view";
    const caption = document.createElement("figcaption");
    caption.textContent = name;
    figure.append(canvas, caption);
    grid.append(figure);
    return { bvh, fk: forwardKinematics(bvh), name, text };
  });
  $("variations-info").textContent = `(${files.length}, side by side)`;
  $("variations-section").hidden = files.length === 0;
}

export function clearResult() {
  view.variations = [];
  $("variations-grid").replaceChildren();
  $("variations-section").hidden = true;
  view.result = null;
  $("result-info").textContent = "";
  const link = $("download");
  if (link.href) URL.revokeObjectURL(link.href);
  link.removeAttribute("href");
  link.hidden = true;
}

export function clearContent() {
  clearResult();
  view.content = null;
  $("content-info").textContent = "";
}

// The download link: the BVH text, or a zip (Blob) of variations.
export function offerDownload(data) {
  const link = $("download");
  if (link.href) URL.revokeObjectURL(link.href);
  const zip = data instanceof Blob;
  link.href = URL.createObjectURL(zip ? data : new Blob([data], { type: "text/plain" }));
  const base = (view.content && view.content.name ? view.content.name : "motion").replace(/\.bvh$/i, "");
  link.download = zip ? `${base}_variations.zip` : `${base}_stylized.bvh`;
  link.textContent = zip ? "Download ZIP" : "Download BVH";
  link.hidden = false;
}

// The clip length the timeline editor works in: the content's, in seconds.
export function contentDuration() {
  return view.content ? view.content.fk.frames * view.content.fk.frameTime : 0;
}

export function setupSkeletonViews() {
  $("play").addEventListener("click", () => setPlaying(!view.playing));
  $("scrub").addEventListener("input", (event) => {
    setPlaying(false);
    const m = master();
    if (m) view.time = Number(event.target.value) * m.fk.frameTime;
  });
  // Drag either view to turn the shared camera.
  for (const canvas of [$("content-canvas"), $("result-canvas")]) {
    let last = null;
    canvas.addEventListener("pointerdown", (event) => {
      last = [event.clientX, event.clientY];
      canvas.setPointerCapture(event.pointerId);
    });
    canvas.addEventListener("pointermove", (event) => {
      if (!last) return;
      view.yaw += (event.clientX - last[0]) * 0.01;
      view.pitch = Math.max(-1.4, Math.min(1.4, view.pitch + (event.clientY - last[1]) * 0.01));
      last = [event.clientX, event.clientY];
    });
    const stop = () => (last = null);
    canvas.addEventListener("pointerup", stop);
    canvas.addEventListener("pointercancel", stop);
  }
}
