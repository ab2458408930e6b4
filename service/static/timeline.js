// The style timeline editor: segments {start, style, blend} in a list on the form and on a
// bar under the preview (POST /transfer's `timeline`). The pure functions at the top need
// no DOM (tests/service/test_web_modules.py runs them in Node).
import { $ } from "./dom.js";

export const DEFAULT_BLEND = 0.5;
export const MIN_SEGMENT = 32 / 30; // one network window, seconds

// The rows as the service wants them, sorted by start; throws Error with a message for the
// user when a segment is unusable (the service checks again against the clip).
export function timelineSegments(rows) {
  const segments = rows
    .map((r) => ({ start: Number(r.start), style: String(r.style || ""), blend: Number(r.blend) }))
    .sort((a, b) => a.start - b.start);
  if (!segments.length) throw new Error("Add at least one segment to the timeline.");
  for (const [k, s] of segments.entries()) {
    if (!s.style) throw new Error(`Segment ${k + 1}: pick a style.`);
    if (!Number.isFinite(s.start) || s.start < 0) throw new Error(`Segment ${k + 1}: start must be >= 0 s.`);
    if (!Number.isFinite(s.blend) || s.blend < 0) throw new Error(`Segment ${k + 1}: blend must be >= 0 s.`);
    if (k > 0 && s.start - segments[k - 1].start < MIN_SEGMENT) {
      throw new Error(`Segment ${k}: lasts ${(s.start - segments[k - 1].start).toFixed(2)} s; ` +
        `a segment needs at least ${MIN_SEGMENT.toFixed(2)} s.`);
    }
  }
  if (segments[0].start !== 0) throw new Error("The first segment must start at 0 s.");
  return segments;
}

// [{start, end, style}] of each segment on a clip of `duration` seconds (for the bar).
export function segmentSpans(segments, duration) {
  return segments.map((s, k) => ({
    start: s.start,
    end: k + 1 < segments.length ? segments[k + 1].start : duration,
    style: s.style,
  }));
}

// --- the editor (DOM) -----------------------------------------------------------------------

const COLORS = ["#2f6fdf", "#e0722b", "#3a9d5d", "#a24bc9", "#c9a227", "#d64565"];

function styleNames() {
  return [...$("style").options].map((o) => o.value).filter(Boolean);
}

function rowValues() {
  return [...$("timeline-rows").querySelectorAll(".segment")].map((row) => ({
    start: row.querySelector(".seg-start").value,
    style: row.querySelector(".seg-style").value,
    blend: row.querySelector(".seg-blend").value,
  }));
}

export function addSegment(start, style) {
  const row = document.createElement("div");
  row.className = "segment";
  const names = styleNames();
  const chosen = style || names[$("timeline-rows").children.length % Math.max(1, names.length)] || "";
  row.innerHTML =
    '<input type="number" class="seg-start" min="0" step="0.1" aria-label="Start (s)">' +
    '<select class="seg-style" aria-label="Style"></select>' +
    '<input type="number" class="seg-blend" min="0" step="0.1" aria-label="Blend (s)">' +
    '<button type="button" class="seg-remove" aria-label="Remove segment">&times;</button>';
  for (const name of names) row.querySelector(".seg-style").add(new Option(name, name));
  row.querySelector(".seg-style").value = chosen;
  row.querySelector(".seg-start").value = String(Math.round(start * 10) / 10);
  row.querySelector(".seg-blend").value = String(DEFAULT_BLEND);
  row.querySelector(".seg-remove").addEventListener("click", () => row.remove());
  $("timeline-rows").append(row);
}

// The form's `timeline` value, or throws Error with a message for the user.
export function timelineField() {
  return JSON.stringify(timelineSegments(rowValues()));
}

// The bar under the preview: the segments in proportion, and the playhead at `time`.
export function renderTimelineBar(time, duration) {
  const bar = $("timeline-bar");
  if (bar.hidden) return;
  let segments;
  try {
    segments = timelineSegments(rowValues());
  } catch {
    segments = [];
  }
  const spans = duration > 0 ? segmentSpans(segments, duration) : [];
  const key = JSON.stringify(spans);
  if (bar.dataset.spans !== key) {
    bar.dataset.spans = key;
    bar.querySelectorAll(".bar-segment").forEach((el) => el.remove());
    spans.forEach((span, k) => {
      const el = document.createElement("div");
      el.className = "bar-segment";
      el.style.left = `${(100 * span.start) / duration}%`;
      el.style.width = `${(100 * Math.max(0, Math.min(duration, span.end) - span.start)) / duration}%`;
      el.style.background = COLORS[k % COLORS.length];
      el.textContent = span.style;
      el.title = `${span.style}: ${span.start.toFixed(1)}-${span.end.toFixed(1)} s`;
      bar.append(el);
    });
  }
  $("timeline-head").style.left = duration > 0 ? `${(100 * Math.min(time, duration)) / duration}%` : "0";
}

export function setupTimelineEditor(contentDuration) {
  $("timeline-add").addEventListener("click", () => {
    const rows = rowValues();
    const last = rows.length ? Math.max(...rows.map((r) => Number(r.start) || 0)) : -MIN_SEGMENT;
    const duration = contentDuration();
    const start = rows.length ? Math.min(last + Math.max(MIN_SEGMENT, duration / 3), duration) : 0;
    addSegment(start);
  });
  // A click on the bar starts a new segment there.
  $("timeline-bar").addEventListener("click", (event) => {
    const duration = contentDuration();
    if (!(duration > 0)) return;
    const box = $("timeline-bar").getBoundingClientRect();
    addSegment(((event.clientX - box.left) / box.width) * duration);
  });
}
