// Messages on the form: a problem's detail next to the field it names, else above Start.
import { $ } from "./dom.js";

// Fields the service may name that are shown next to another control of the page.
const FIELD_ALIASES = { style_code_id: "style", mix: "style", style_bvh: "video", file: "" };

export function errorSlot(field) {
  const name = field in FIELD_ALIASES ? FIELD_ALIASES[field] : field || "";
  return document.querySelector(`.error[data-error-for="${CSS.escape(name)}"]`);
}

export function putError(slot, message) {
  slot.textContent = message;
  const wrapper = slot.closest(".field");
  if (wrapper) wrapper.classList.add("has-error");
}

// Shows a message next to the control for `field` (or above the Start button); returns false.
export function showError(field, message) {
  const slot = errorSlot(field);
  // A field that is hidden (the other choice is selected) cannot show its message.
  putError(slot && !slot.closest("[hidden]") ? slot : $("general-error"), message);
  return false;
}

export function clearError(field) {
  const slot = errorSlot(field);
  if (!slot) return;
  slot.textContent = "";
  const wrapper = slot.closest(".field");
  if (wrapper) wrapper.classList.remove("has-error");
}

export function clearAllErrors() {
  document.querySelectorAll(".error").forEach((slot) => (slot.textContent = ""));
  document.querySelectorAll(".has-error").forEach((el) => el.classList.remove("has-error"));
}

export function showApiError(err, defaultField = "") {
  showError(err.field || defaultField, err.message);
}

export function setStatus(stateName, text) {
  const status = $("status");
  status.dataset.state = stateName;
  status.textContent = text;
}
