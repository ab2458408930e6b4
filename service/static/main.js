// The Stylize web page: plain JavaScript modules, no libraries, no build step.
// Wires the controls to the modules and runs the animation clock.
import { $ } from "./dom.js";
import { clearError } from "./errors.js";
import { downloadGlb, onSubmit } from "./jobs.js";
import { drawKeypoints, onVideoChosen, setupVideo } from "./keypoints.js";
import {
  loadPickers, motionNames, onBvhChosen, onContentKindChanged, onStoredMotionChosen, setupChoice,
  setupDrop,
} from "./upload.js";
import { addSegment, renderTimelineBar, setupTimelineEditor } from "./timeline.js";
import { advance, contentDuration, renderSkeletons, setupSkeletonViews, view } from "./viewer.js";
import { setupTimeline, setupWebcam } from "./webcam.js";

let lastTick = null;

function tick(now) {
  if (lastTick !== null) advance((now - lastTick) / 1000);
  lastTick = now;
  if (!$("preview-section").hidden) {
    renderSkeletons();
    renderTimelineBar(view.time, contentDuration());
  }
  if (!$("video-section").hidden) drawKeypoints();
  requestAnimationFrame(tick);
}

function start() {
  setupChoice("content-kind", onContentKindChanged);
  setupChoice("style-kind", (kind) => {
    $("timeline-bar").hidden = kind !== "timeline";
    if (kind === "timeline" && !$("timeline-rows").children.length) addSegment(0);
  });
  setupTimelineEditor(contentDuration);
  setupDrop("bvh-drop", $("bvh"));
  setupDrop("video-drop", $("video"));
  setupSkeletonViews();
  setupVideo();
  setupWebcam();
  setupTimeline();
  $("download-glb").addEventListener("click", downloadGlb);
  $("bvh").addEventListener("change", (e) => {
    if (e.target.files[0]) onBvhChosen(e.target.files[0]);
  });
  $("video").addEventListener("change", (e) => {
    if (e.target.files[0]) onVideoChosen(e.target.files[0]);
  });
  $("motion_id").addEventListener("change", (e) => {
    onStoredMotionChosen(e.target.value, motionNames.get(e.target.value));
  });
  $("style").addEventListener("change", () => clearError("style"));
  $("strength").addEventListener("input", (e) => {
    $("strength-value").textContent = Number(e.target.value).toFixed(2);
  });
  $("keep_posture").addEventListener("input", (e) => {
    $("keep_posture-value").textContent = Number(e.target.value).toFixed(2);
  });
  $("transfer-form").addEventListener("submit", onSubmit);
  $("api-key").addEventListener("change", () => {
    clearError("motion_id");
    clearError("style");
    loadPickers();
  });
  loadPickers();
  requestAnimationFrame(tick);
}

start();
