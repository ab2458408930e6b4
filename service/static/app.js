// The Stylize web page: plain JavaScript, no libraries.
// Talks to the service's REST API (relative URLs, or ?api=URL for a service on another origin),
// parses BVH itself and draws skeletons and 2D keypoints with the canvas API.
"use strict";

(() => {
  const { parseBVH, forwardKinematics } = window.StylizeBVH; // static/bvh.js
  const $ = (id) => document.getElementById(id);
  const params = new URLSearchParams(location.search);
  const API_BASE = new URL(params.get("api") || ".", location.href);
  const POLL_MS = 300;

  // ---------------------------------------------------------------- API calls and errors

  class ApiError extends Error {
    constructor(problem, status) {
      let detail = problem.detail;
      let field = problem.field || null;
      if (Array.isArray(detail)) {
        // FastAPI's default validation body: [{loc: [..., "name"], msg}, ...]
        field = field || lastOf(detail[0] && detail[0].loc);
        detail = detail.map((d) => d.msg || JSON.stringify(d)).join("; ");
      }
      super(detail || problem.title || `The service answered HTTP ${status}.`);
      this.field = typeof field === "string" ? field : null;
      this.status = status;
    }
  }

  function lastOf(list) {
    return Array.isArray(list) && list.length ? list[list.length - 1] : null;
  }

  function apiUrl(path) {
    return new URL(path, API_BASE).toString();
  }

  function authHeaders() {
    const key = $("api-key").value.trim();
    return key ? { "X-API-Key": key } : {};
  }

  async function request(path, options = {}) {
    let response;
    try {
      response = await fetch(apiUrl(path), {
        ...options,
        headers: { ...authHeaders(), ...(options.headers || {}) },
      });
    } catch (err) {
      throw new ApiError({ detail: `Cannot reach the service (${err.message}).` }, 0);
    }
    if (!response.ok) throw await apiErrorOf(response);
    return response;
  }

  async function apiErrorOf(response) {
    const text = await response.text().catch(() => "");
    let problem;
    try {
      problem = JSON.parse(text);
    } catch {
      problem = { detail: text.trim().slice(0, 300) };
    }
    if (!problem || typeof problem !== "object") problem = {};
    return new ApiError(problem, response.status);
  }

  // Fields the service may name that are shown next to another control of the page.
  const FIELD_ALIASES = { style_code_id: "style", mix: "style", style_bvh: "video", file: "" };

  function errorSlot(field) {
    const name = field in FIELD_ALIASES ? FIELD_ALIASES[field] : field || "";
    return document.querySelector(`.error[data-error-for="${CSS.escape(name)}"]`);
  }

  function putError(slot, message) {
    slot.textContent = message;
    const wrapper = slot.closest(".field");
    if (wrapper) wrapper.classList.add("has-error");
  }

  // Shows a message next to the control for `field` (or above the Start button); returns false.
  function showError(field, message) {
    const slot = errorSlot(field);
    // A field that is hidden (the other choice is selected) cannot show its message.
    putError(slot && !slot.closest("[hidden]") ? slot : $("general-error"), message);
    return false;
  }

  function clearError(field) {
    const slot = errorSlot(field);
    if (!slot) return;
    slot.textContent = "";
    const wrapper = slot.closest(".field");
    if (wrapper) wrapper.classList.remove("has-error");
  }

  function clearAllErrors() {
    document.querySelectorAll(".error").forEach((slot) => (slot.textContent = ""));
    document.querySelectorAll(".has-error").forEach((el) => el.classList.remove("has-error"));
  }

  function showApiError(err, defaultField = "") {
    showError(err.field || defaultField, err.message);
  }

  function setStatus(stateName, text) {
    const status = $("status");
    status.dataset.state = stateName;
    status.textContent = text;
  }

  const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));

  function describe(bvh) {
    const fps = Math.round(100 / bvh.frameTime) / 100; // 120, 29.97, ...
    const seconds = bvh.frames * bvh.frameTime;
    return `(${bvh.joints.length} joints, ${bvh.frames} frames, ${fps} fps, ${seconds.toFixed(2)} s)`;
  }

  // ---------------------------------------------------------------- skeleton views

  const view = {
    content: null, // {bvh, fk, name}
    result: null, // {bvh, fk, text}
    yaw: 0.6,
    pitch: 0.25,
    playing: true,
    time: 0,
    lastTick: null,
  };

  // The shared camera: fits the bounding box of everything shown, over the whole clip.
  function camera() {
    const shown = [view.content, view.result].filter(Boolean).map((m) => m.fk);
    const min = [0, 1, 2].map((a) => Math.min(...shown.map((fk) => fk.min[a])));
    const max = [0, 1, 2].map((a) => Math.max(...shown.map((fk) => fk.max[a])));
    const center = [0, 1, 2].map((a) => (min[a] + max[a]) / 2);
    const radius = Math.max(1e-6, Math.hypot(max[0] - min[0], max[1] - min[1], max[2] - min[2]) / 2);
    return { min, max, center, radius, yaw: view.yaw, pitch: view.pitch };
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

  function fitCanvas(canvas) {
    const ratio = window.devicePixelRatio || 1;
    const width = Math.max(1, Math.round(canvas.clientWidth * ratio));
    const height = Math.max(1, Math.round(canvas.clientHeight * ratio));
    if (canvas.width !== width || canvas.height !== height) {
      canvas.width = width;
      canvas.height = height;
    }
    return [width, height, ratio];
  }

  function drawSkeleton(canvas, motion, frame, color) {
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
    const cam = camera();
    const project = projector(cam, width, height);

    // Ground grid at the lowest point of the clip.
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

  // The clip that sets the timeline: the longer of the two.
  function master() {
    const shown = [view.content, view.result].filter(Boolean);
    if (!shown.length) return null;
    return shown.reduce((a, b) => (b.fk.frames * b.fk.frameTime > a.fk.frames * a.fk.frameTime ? b : a));
  }

  function frameAt(motion, time) {
    return motion ? Math.min(motion.fk.frames - 1, Math.floor(time / motion.fk.frameTime + 1e-6)) : 0;
  }

  function renderSkeletons() {
    drawSkeleton($("content-canvas"), view.content, frameAt(view.content, view.time), "#2f6fdf");
    drawSkeleton($("result-canvas"), view.result, frameAt(view.result, view.time), "#e0722b");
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

  function setPlaying(playing) {
    view.playing = playing;
    $("play").textContent = playing ? "Pause" : "Play";
  }

  function showMotion(slot, text, name) {
    const bvh = parseBVH(text);
    view[slot] = { bvh, fk: forwardKinematics(bvh), name, text };
    $(`${slot}-info`).textContent = describe(bvh);
    $("preview-section").hidden = false;
  }

  function clearResult() {
    view.result = null;
    $("result-info").textContent = "";
    const link = $("download");
    if (link.href) URL.revokeObjectURL(link.href);
    link.removeAttribute("href");
    link.hidden = true;
  }

  function setupSkeletonViews() {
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

  // ---------------------------------------------------------------- video and 2D keypoints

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

  function drawKeypoints() {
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

  async function onVideoChosen(file) {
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

  function setupVideo() {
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

  // ---------------------------------------------------------------- inputs and pickers

  function chosenKind(name) {
    return document.querySelector(`input[name="${name}"]:checked`).value;
  }

  function setupChoice(name, onChange) {
    const update = () => {
      const kind = chosenKind(name);
      const fieldset = document.querySelector(`input[name="${name}"]`).closest("fieldset");
      fieldset.querySelectorAll(".field[data-kind]").forEach((el) => (el.hidden = el.dataset.kind !== kind));
      return kind;
    };
    document.querySelectorAll(`input[name="${name}"]`).forEach((radio) =>
      radio.addEventListener("change", () => {
        const kind = update();
        if (onChange) onChange(kind);
      }));
    update();
  }

  // Switching between an uploaded BVH and a stored motion previews the one now chosen.
  function onContentKindChanged(kind) {
    if (kind === "upload") {
      const file = $("bvh").files[0];
      if (file) onBvhChosen(file);
      else clearContent();
    } else {
      const select = $("motion_id");
      if (select.value) onStoredMotionChosen(select.value, motionNames.get(select.value));
      else clearContent();
    }
  }

  function clearContent() {
    clearResult();
    view.content = null;
    $("content-info").textContent = "";
  }

  function setupDrop(zoneId, input) {
    const zone = $(zoneId);
    zone.addEventListener("dragover", (event) => {
      event.preventDefault();
      zone.classList.add("over");
    });
    zone.addEventListener("dragleave", () => zone.classList.remove("over"));
    zone.addEventListener("drop", (event) => {
      event.preventDefault();
      zone.classList.remove("over");
      if (!event.dataTransfer.files.length) return;
      input.files = event.dataTransfer.files;
      input.dispatchEvent(new Event("change"));
    });
  }

  async function onBvhChosen(file) {
    clearError("bvh");
    clearResult();
    try {
      showMotion("content", await file.text(), file.name);
      view.time = 0;
    } catch (err) {
      view.content = null;
      showError("bvh", `This is not a BVH file the page can read: ${err.message}.`);
    }
  }

  async function onStoredMotionChosen(id, name) {
    clearError("motion_id");
    clearResult();
    if (!id) return clearContent();
    try {
      const text = await (await request(`motions/${encodeURIComponent(id)}`)).text();
      showMotion("content", text, name);
      view.time = 0;
    } catch (err) {
      showApiError(err, "motion_id");
    }
  }

  const motionNames = new Map(); // stored motion id -> its name, for the download's file name

  function listOf(body, key) {
    return Array.isArray(body) ? body : (body && body[key]) || [];
  }

  function fillSelect(select, items, emptyText) {
    select.textContent = "";
    const placeholder = new Option(items.length ? "Choose..." : emptyText, "");
    select.add(placeholder);
    for (const [value, label] of items) select.add(new Option(label, value));
  }

  async function loadPickers() {
    try {
      const motions = listOf(await (await request("motions")).json(), "motions");
      motions.forEach((m) => motionNames.set(String(m.id), m.name || String(m.id)));
      fillSelect($("motion_id"), motions.map((m) => [m.id, motionLabel(m)]), "(no stored motions)");
    } catch (err) {
      fillSelect($("motion_id"), [], "(not available)");
      putError(errorSlot("motion_id"), `Cannot list the stored motions: ${err.message}`);
    }
    try {
      const styles = listOf(await (await request("styles")).json(), "styles");
      const names = styles.map((s) => (typeof s === "string" ? s : s.name || s.style));
      fillSelect($("style"), names.map((n) => [n, n]), "(no library styles)");
    } catch (err) {
      fillSelect($("style"), [], "(not available)");
      putError(errorSlot("style"), `Cannot list the library styles: ${err.message}`);
    }
  }

  function motionLabel(m) {
    const parts = [m.name || m.id];
    if (m.frames) parts.push(`${m.frames} frames`);
    if (m.duration) parts.push(`${Number(m.duration).toFixed(1)} s`);
    return parts.join(" · ");
  }

  // ---------------------------------------------------------------- the transfer job

  function buildForm() {
    const fd = new FormData();
    let ok = true;
    if (chosenKind("content-kind") === "upload") {
      const file = $("bvh").files[0];
      if (file) fd.append("bvh", file, file.name);
      else ok = showError("bvh", "Choose a BVH file, or pick a stored motion.");
    } else {
      const id = $("motion_id").value;
      if (id) fd.append("motion_id", id);
      else ok = showError("motion_id", "Pick a stored motion, or upload a BVH file.");
    }
    if (chosenKind("style-kind") === "video") {
      const file = $("video").files[0];
      if (file) fd.append("video", file, file.name);
      else ok = showError("video", "Choose a video, or pick a library style.") && ok;
    } else {
      const style = $("style").value;
      if (style) fd.append("style", style);
      else ok = showError("style", "Pick a library style, or upload a video.") && ok;
    }
    fd.append("strength", $("strength").value);
    fd.append("foot_fix", String($("foot_fix").checked));
    fd.append("velocity_warp", String($("velocity_warp").checked));
    return ok ? fd : null;
  }

  function showProgress(job) {
    const progress = $("progress");
    progress.hidden = false;
    const fraction = Math.max(0, Math.min(1, Number(job.progress) || 0));
    progress.value = fraction;
    const stage = job.stage || job.state || "working";
    setStatus("running", `${stage}... ${Math.round(fraction * 100)}%`);
  }

  function jobError(job) {
    const error = job.error || {};
    return new ApiError(error, error.status || 0);
  }

  // POST /jobs/transfer -> 202 {id, state}; poll GET /jobs/{id} (state queued | running |
  // done | failed, stage, progress 0..1, error: a problem document); then GET job.result.
  async function runJob(form) {
    setStatus("running", "Uploading...");
    const accepted = await (await request("jobs/transfer", { method: "POST", body: form })).json();
    let job = accepted;
    while (job.state !== "done") {
      if (job.state === "failed") throw jobError(job);
      showProgress(job);
      await sleep(POLL_MS);
      job = await (await request(`jobs/${encodeURIComponent(accepted.id)}`)).json();
    }
    showProgress({ ...job, stage: "downloading result" });
    return await (await request(job.result)).text();
  }

  function offerDownload(text) {
    const link = $("download");
    if (link.href) URL.revokeObjectURL(link.href);
    link.href = URL.createObjectURL(new Blob([text], { type: "text/plain" }));
    const base = (view.content && view.content.name ? view.content.name : "motion").replace(/\.bvh$/i, "");
    link.download = `${base}_stylized.bvh`;
    link.hidden = false;
  }

  async function onSubmit(event) {
    event.preventDefault();
    clearAllErrors();
    const form = buildForm();
    if (!form) return;
    const button = $("start");
    button.disabled = true;
    clearResult();
    try {
      const text = await runJob(form);
      try {
        showMotion("result", text, "result");
      } catch (err) {
        throw new ApiError({ detail: `The service answered a BVH the page cannot read: ${err.message}.` }, 0);
      }
      offerDownload(text);
      view.time = 0;
      setPlaying(true);
      setStatus("done", "Done: the stylized motion is on the right.");
    } catch (err) {
      setStatus("error", "The transfer did not finish.");
      showApiError(err);
    } finally {
      $("progress").hidden = true;
      button.disabled = false;
    }
  }

  // ---------------------------------------------------------------- start

  function tick(now) {
    if (view.lastTick !== null && view.playing) {
      const m = master();
      if (m) view.time = (view.time + (now - view.lastTick) / 1000) % (m.fk.frames * m.fk.frameTime);
    }
    view.lastTick = now;
    if (!$("preview-section").hidden) renderSkeletons();
    if (!$("video-section").hidden) drawKeypoints();
    requestAnimationFrame(tick);
  }

  function start() {
    setupChoice("content-kind", onContentKindChanged);
    setupChoice("style-kind");
    setupDrop("bvh-drop", $("bvh"));
    setupDrop("video-drop", $("video"));
    setupSkeletonViews();
    setupVideo();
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
})();
