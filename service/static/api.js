// Calls to the service's REST API: relative URLs, or ?api=URL for a service on another origin.
// Every failure becomes an ApiError with the problem document's detail and field.
import { $ } from "./dom.js";

const params = new URLSearchParams(location.search);
const API_BASE = new URL(params.get("api") || ".", location.href);

export class ApiError extends Error {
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

// fetch() against the service; answers the Response, throws an ApiError unless it is 2xx.
export async function request(path, options = {}) {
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

// Lists may come bare or wrapped ({"motions": [...]}).
export function listOf(body, key) {
  return Array.isArray(body) ? body : (body && body[key]) || [];
}
