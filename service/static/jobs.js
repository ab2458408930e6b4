// The transfer: the form as multipart, run as a job (POST /jobs/transfer, then poll), and
// the result shown next to the content.
import { ApiError, request } from "./api.js";
import { $, sleep } from "./dom.js";
import { clearAllErrors, setStatus, showApiError, showError } from "./errors.js";
import { chosenKind } from "./upload.js";
import { clearResult, offerDownload, setPlaying, showMotion, view } from "./viewer.js";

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

export async function onSubmit(event) {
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
