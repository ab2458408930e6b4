// The form's inputs: content and style choices, file drops, the stored-motion and library
// style pickers, and previewing the chosen content.
import { listOf, request } from "./api.js";
import { $ } from "./dom.js";
import { clearError, errorSlot, putError, showApiError, showError } from "./errors.js";
import { clearContent, clearResult, showMotion, view } from "./viewer.js";

export const motionNames = new Map(); // stored motion id -> its name, for the download's file name

export function chosenKind(name) {
  return document.querySelector(`input[name="${name}"]:checked`).value;
}

// Radio buttons `name` show the .field[data-kind] of their fieldset that matches the choice.
export function setupChoice(name, onChange) {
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
export function onContentKindChanged(kind) {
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

export function setupDrop(zoneId, input) {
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

export async function onBvhChosen(file) {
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

export async function onStoredMotionChosen(id, name) {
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

function fillSelect(select, items, emptyText) {
  select.textContent = "";
  const placeholder = new Option(items.length ? "Choose..." : emptyText, "");
  select.add(placeholder);
  for (const [value, label] of items) select.add(new Option(label, value));
}

function motionLabel(m) {
  const parts = [m.name || m.id];
  if (m.frames) parts.push(`${m.frames} frames`);
  if (m.duration) parts.push(`${Number(m.duration).toFixed(1)} s`);
  return parts.join(" · ");
}

// GET /motions and GET /styles into the two pickers.
export async function loadPickers() {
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
