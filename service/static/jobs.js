// The transfer: the form as multipart, run as a job (POST /jobs/transfer, then poll), and
// the result shown next to the content.
import { ApiError, request } from "./api.js";
import { $, sleep } from "./dom.js";
import { clearAllErrors, setStatus, showApiError, showError } from "./errors.js";
import { chosenKind } from "./upload.js";
import { timelineField } from "./timeline.js";
import { styleRange } from "./webcam.js";
import { clearResult, offerDownload, setPlaying, showMotion, showVariations, view } from "./viewer.js";
import { readZip } from "./zip.js";

const POLL_MS = 300;

// The form's fields for the service, or null (with the messages shown) when one is missing.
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
    else ok = showError("video", "Choose or record a video, or pick a library style.") && ok;
    styleRange(fd);
  } else if (chosenKind("style-kind") === "timeline") {
    try {
      fd.append("timeline", timelineField());
    } catch (err) {
      ok = showError("timeline", err.message) && ok;
    }
  } else {
    const style = $("style").value;
    if (style) fd.append("style", style);
    else ok = showError("style", "Pick a library style, or upload a video.") && ok;
  }
  const variations = $("variations").value.trim();
  if (variations) {
    fd.append("variations", variations);
    fd.append("seed", $("seed").value.trim() || "0");
    if (!$("variation_timing").checked) fd.append("variation_timing", "0");
    if (!$("variation_noise").checked) fd.append("variation_noise", "0");
  }
  fd.append("strength", $("strength").value);
  fd.append("keep_posture", $("keep_posture").value);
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
  const response = await request(job.result);
  const zip = (response.headers.get("Content-Type") || "").includes("zip");
  const body = zip ? await response.blob() : await response.text();
  return { body, zip, headers: response.headers, result: job.result };
}

// The variations' zip: each BVH shown side by side, the first also as "the" result.
async function showZip(blob) {
  const files = await readZip(await blob.arrayBuffer());
  const decoder = new TextDecoder();
  const texts = files.map((f) => ({ name: f.name, text: decoder.decode(f.data) }));
  showMotion("result", texts[0].text, "result");
  showVariations(texts);
  return texts.length;
}

// What the service used: the content's frames and up axis, the style clip's frames and
// how sure the keypoint model was about them.
function describeResult(headers) {
  const parts = [`content frames ${headers.get("X-Frame-Range") || "?"}`,
    `up axis ${headers.get("X-Up-Axis") || "?"}`, `${headers.get("X-Frames") || "?"} frames out`];
  const styleFrames = headers.get("X-Style-Frame-Range");
  if (styleFrames) {
    parts.push(`style video frames ${styleFrames}`);
    parts.push(`style confidence ${Number(headers.get("X-Style-Confidence")).toFixed(2)}`);
  }
  $("result-facts").textContent = `Used: ${parts.join(" · ")}.`;
}

// The same result as GLB (GET /jobs/{id}/result?format=glb converts it).
let glbResult = null;
export async function downloadGlb() {
  if (!glbResult) return;
  try {
    const blob = await (await request(`${glbResult}?format=glb`)).blob();
    const link = document.createElement("a");
    link.href = URL.createObjectURL(blob);
    link.download = $("download").download.replace(/\.bvh$/i, ".glb");
    link.click();
    setTimeout(() => URL.revokeObjectURL(link.href), 10000);
  } catch (err) {
    showApiError(err);
  }
}

export async function onSubmit(event) {
  event.preventDefault();
  clearAllErrors();
  const form = buildForm();
  if (!form) return;
  const button = $("start");
  button.disabled = true;
  clearResult();
  $("download-glb").hidden = true;
  $("result-facts").textContent = "";
  try {
    const { body, zip, headers, result } = await runJob(form);
    let count = 0;
    try {
      if (zip) count = await showZip(body);
      else showMotion("result", body, "result");
    } catch (err) {
      throw new ApiError({ detail: `The service answered a result the page cannot read: ${err.message}.` }, 0);
    }
    offerDownload(body);
    describeResult(headers);
    glbResult = zip ? null : result;
    $("download-glb").hidden = zip;
    view.time = 0;
    setPlaying(true);
    setStatus("done", zip ? `Done: ${count} variations, side by side below.`
      : "Done: the stylized motion is on the right.");
  } catch (err) {
    setStatus("error", "The transfer did not finish.");
    showApiError(err);
  } finally {
    $("progress").hidden = true;
    button.disabled = false;
  }
}
