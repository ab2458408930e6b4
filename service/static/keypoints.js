// The chosen video, with the 2D keypoints the service detects in it (POST /pose2d) drawn
// over it frame by frame.
import { request } from "./api.js";
import { $, fitCanvas } from "./dom.js";
import { clearError, showApiError } from "./errors.js";

const COCO_BONES = [
  ["left_shoulder", "right_shoulder"], ["left_hip", "right_hip"],
  ["left_shoulder", "left_hip"], ["right_shoulder", "right_hip"],
  ["left_shoulder", "left_elbow"], ["left_elbow", "left_wrist"],
  ["right_shoulder", "right_elbow"], ["right_elbow", "right_wrist"],
  ["left_hip", "left_knee"], ["left_knee", "left_ankle"],
  ["right_hip", "right_knee"], ["right_knee", "right_ankle"],
  ["nose", "left_eye"], ["nose", "right_eye"], ["left_eye", "left_ear"], ["right_eye", "right_ear"],
  ["left_ankle", "left_heel"], ["left_heel", "left_foot_index"], ["left_ankle", "left_foot_index"],
  ["right_ankle", "right_heel"], ["right_heel", "right_foot_index"], ["right_ankle", "right_foot_index"],
];
const MIN_CONFIDENCE = 0.3;

const video = { tracks: null, bones: [], request: 0, url: null, fallbackStart: null };

function setKeypointStatus(stateName, text) {
  const el = $("keypoint-status");
  el.dataset.state = stateName;
  el.textContent = text;
}

function useTracks(tracks) {
  const index = new Map((tracks.joints || []).map((name, i) => [name, i]));
  video.tracks = tracks;
  video.bones = COCO_BONES.filter(([a, b]) => index.has(a) && index.has(b))
    .map(([a, b]) => [index.get(a), index.get(b)]);
  const found = (tracks.person_found || tracks.frames.map(Boolean)).filter(Boolean).length;
  setKeypointStatus("done", `${tracks.joints.length} keypoints tracked in ${found} of ` +
    `${tracks.frames.length} frames (${tracks.model || "pose model"}).`);
}

function currentVideoFrame() {
  const t = video.tracks;
  const player = $("video-player");
  let seconds = player.currentTime;
  if (video.fallbackStart !== null) {
    // The browser cannot decode this video: animate the keypoints on their own clock.
    seconds = ((performance.now() - video.fallbackStart) / 1000) % (t.frames.length / t.fps);
  }
  return Math.min(t.frames.length - 1, Math.floor(seconds * t.fps + 1e-3));
}

export function drawKeypoints() {
  const canvas = $("keypoints");
  const [width, height, ratio] = fitCanvas(canvas);
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, width, height);
  const t = video.tracks;
  if (!t || !t.frames.length) return;
  const keypoints = t.frames[currentVideoFrame()];
  if (!keypoints) return;
  // The video is drawn "contain" in its box: fit the source frame the same way.
  const scale = Math.min(width / t.width, height / t.height);
  const ox = (width - t.width * scale) / 2;
  const oy = (height - t.height * scale) / 2;
  const at = (k) => [ox + keypoints[k][0] * scale, oy + keypoints[k][1] * scale];
  const seen = (k) => keypoints[k] && keypoints[k][2] >= MIN_CONFIDENCE;
  ctx.lineWidth = 3 * ratio;
  ctx.strokeStyle = "rgba(80, 230, 120, 0.9)";
  ctx.beginPath();
  for (const [a, b] of video.bones) {
    if (!seen(a) || !seen(b)) continue;
    ctx.moveTo(...at(a));
    ctx.lineTo(...at(b));
  }
  ctx.stroke();
  ctx.fillStyle = "rgba(255, 60, 60, 0.95)";
  keypoints.forEach((_, k) => {
    if (!seen(k)) return;
    const [x, y] = at(k);
    ctx.beginPath();
    ctx.arc(x, y, 3.5 * ratio, 0, 2 * Math.PI);
    ctx.fill();
  });
}

async function fetchTracks(file) {
  const form = new FormData();
  form.append("video", file, file.name);
  return await (await request("pose2d", { method: "POST", body: form })).json();
}

export async function onVideoChosen(file) {
  clearError("video");
  const section = $("video-section");
  const player = $("video-player");
  if (video.url) URL.revokeObjectURL(video.url);
  video.url = URL.createObjectURL(file);
  video.tracks = null;
  video.fallbackStart = null;
  player.style.aspectRatio = "";
  player.src = video.url;
  player.play().catch(() => {});
  section.hidden = false;
  setKeypointStatus("running", "Detecting 2D keypoints...");
  const ticket = ++video.request;
  try {
    const tracks = await fetchTracks(file);
    if (ticket !== video.request) return; // another video was chosen meanwhile
    if (!tracks.fps && player.duration) tracks.fps = tracks.frames.length / player.duration;
    if (!tracks.width) [tracks.width, tracks.height] = [player.videoWidth, player.videoHeight];
    useTracks(tracks);
  } catch (err) {
    if (ticket !== video.request) return;
    setKeypointStatus("error", "No keypoints.");
    showApiError(err, "video");
  }
}

export function setupVideo() {
  const player = $("video-player");
  player.addEventListener("error", () => {
    video.fallbackStart = performance.now();
    player.removeAttribute("src");
    player.style.aspectRatio = video.tracks ? `${video.tracks.width} / ${video.tracks.height}` : "1 / 1";
    setKeypointStatus($("keypoint-status").dataset.state,
      `${$("keypoint-status").textContent} This browser cannot play the video itself; ` +
      "the keypoints are shown on their own.");
  });
}
