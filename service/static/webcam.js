// The style clip: record one from the webcam (MediaRecorder) into the video input, and
// choose its start and end on a timeline (sent as style_start / style_end).
import { $ } from "./dom.js";
import { showError } from "./errors.js";

const recording = { recorder: null, stream: null, chunks: [] };

export function setupWebcam() {
  const button = $("record");
  if (!navigator.mediaDevices || !window.MediaRecorder) {
    button.disabled = true;
    $("record-status").textContent = "This browser cannot record from a webcam.";
    return;
  }
  button.addEventListener("click", () => (recording.recorder ? stop() : start()));
}

async function start() {
  try {
    recording.stream = await navigator.mediaDevices.getUserMedia({ video: true, audio: false });
  } catch (err) {
    showError("video", `No webcam to record from (${err.message}).`);
    return;
  }
  const preview = $("webcam-preview");
  preview.srcObject = recording.stream;
  preview.hidden = false;
  preview.play();
  recording.chunks = [];
  recording.recorder = new MediaRecorder(recording.stream);
  recording.recorder.ondataavailable = (e) => e.data.size && recording.chunks.push(e.data);
  recording.recorder.onstop = finish;
  recording.recorder.start();
  $("record").textContent = "Stop recording";
  $("record-status").textContent = "Recording... move in the style, whole body in view.";
}

function stop() {
  recording.recorder.stop();
  recording.stream.getTracks().forEach((t) => t.stop());
}

// The recording becomes the chosen video file, as if it had been uploaded.
function finish() {
  const type = recording.recorder.mimeType || "video/webm";
  const file = new File(recording.chunks, "webcam.webm", { type });
  recording.recorder = null;
  $("webcam-preview").hidden = true;
  $("record").textContent = "Record from webcam";
  $("record-status").textContent = `Recorded ${(file.size / 1e6).toFixed(1)} MB.`;
  const transfer = new DataTransfer();
  transfer.items.add(file);
  $("video").files = transfer.files;
  $("video").dispatchEvent(new Event("change"));
}

// The timeline spans the chosen video once the player knows its duration.
export function setupTimeline() {
  const player = $("video-player");
  const [start, end] = [$("style_start"), $("style_end")];
  player.addEventListener("loadedmetadata", () => {
    const seconds = Number.isFinite(player.duration) ? player.duration : 0;
    for (const input of [start, end]) input.max = seconds.toFixed(1);
    start.value = 0;
    end.value = seconds.toFixed(1);
    $("style-timeline").hidden = !(seconds > 0);
    show();
  });
  const show = () => {
    $("style-start-value").textContent = `${Number(start.value).toFixed(1)} s`;
    $("style-end-value").textContent = `${Number(end.value).toFixed(1)} s`;
  };
  start.addEventListener("input", () => {
    if (Number(start.value) > Number(end.value)) end.value = start.value;
    player.currentTime = Number(start.value);
    show();
  });
  end.addEventListener("input", () => {
    if (Number(end.value) < Number(start.value)) start.value = end.value;
    player.currentTime = Number(end.value);
    show();
  });
}

// style_start / style_end for the form, only when the range is not the whole clip.
export function styleRange(fd) {
  if ($("style-timeline").hidden) return;
  const [start, end] = [Number($("style_start").value), Number($("style_end").value)];
  if (start > 0) fd.append("style_start", String(start));
  if (end < Number($("style_end").max)) fd.append("style_end", String(end));
}
