/* gaitopt studio: the page. Plain JS, no libraries; talks to the studio's JSON API (server.py). */
"use strict";

const $ = (sel, root = document) => root.querySelector(sel);
const $$ = (sel, root = document) => Array.from(root.querySelectorAll(sel));
const COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22"];
const LIMIT = "#d62728";
const POLL_MS = 100;

const state = {
  options: null,
  current: null, // the gait payload shown in the animation and results tabs
  inflight: null, // the job being waited for
  pending: false, // another solve asked for while one runs (auto-solve coalesces)
  lib: { path: null, info: null, entries: [], A: null, B: null },
};

// --- helpers ---------------------------------------------------------------------------------
async function api(method, url, body) {
  const init = { method, headers: {} };
  if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  let response;
  try {
    response = await fetch(url, init);
  } catch (err) {
    throw new Error(`the studio server does not answer (${err.message})`);
  }
  let data = null;
  try {
    data = await response.json();
  } catch (err) {
    throw new Error(`${url}: HTTP ${response.status}, not JSON`);
  }
  if (!response.ok) {
    const error = new Error(data && data.error ? data.error : `HTTP ${response.status}`);
    error.status = response.status;
    throw error;
  }
  return data;
}

function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === null || v === undefined || v === false) continue;
    if (k === "class") node.className = v;
    else if (k === "text") node.textContent = v;
    else if (k.startsWith("on")) node.addEventListener(k.slice(2), v);
    else node.setAttribute(k, v === true ? "" : v);
  }
  for (const c of children) if (c !== null && c !== undefined) node.append(c);
  return node;
}

function fmt(v, digits = 4) {
  if (v === null || v === undefined) return "–";
  if (typeof v === "boolean") return v ? "yes" : "no";
  if (typeof v !== "number") return String(v);
  if (!Number.isFinite(v)) return "–";
  if (v !== 0 && (Math.abs(v) < 1e-3 || Math.abs(v) >= 1e5)) return v.toExponential(2);
  return Number(v.toPrecision(digits)).toString();
}
const fixed = (v, d) => (typeof v === "number" && Number.isFinite(v) ? v.toFixed(d) : "–");

let toastTimer = null;
function toast(message, bad = false) {
  const t = $("#toast");
  t.textContent = message;
  t.className = bad ? "bad" : "";
  t.hidden = false;
  clearTimeout(toastTimer);
  toastTimer = setTimeout(() => (t.hidden = true), bad ? 7000 : 3500);
}

function showError(node, message) {
  node.textContent = message || "";
  node.hidden = !message;
}

// --- tabs ------------------------------------------------------------------------------------
function selectTab(name) {
  for (const b of $$("#tabs button")) b.setAttribute("aria-selected", String(b.dataset.tab === name));
  for (const s of $$(".tab")) s.hidden = s.id !== `tab-${name}`;
  document.body.dataset.tab = name;
  if (name === "results") renderPlots();
  if (name === "animation") loadAnimation();
}

// --- parameters ------------------------------------------------------------------------------
function robotInfo(name) {
  return state.options.robots.find((r) => r.name === name);
}

function fillParameters(options) {
  const robot = $("#robot");
  robot.replaceChildren(...options.robots.map((r) => el("option", { value: r.name, text: r.name })));
  robot.value = options.defaults.robot;
  $("#scheme").replaceChildren(
    ...options.schemes.map((s) =>
      el("option", { value: s, text: `${s} (${options.default_intervals[s]} intervals)` })
    )
  );
  $("#scheme").value = options.defaults.scheme;
  $("#costs").replaceChildren(
    ...options.costs.map((c) =>
      el("label", {}, el("input", { type: "radio", name: "cost", value: c, checked: c === options.defaults.cost }), c)
    )
  );
  $("#style").replaceChildren(
    el("option", { value: "", text: "none: solve the cost above" }),
    ...(options.styles || []).map((name) => el("option", { value: name, text: `${name} (its cost recipe)` }))
  );
  const s = options.step_length;
  for (const input of [$("#tl"), $("#tl-number")]) {
    Object.assign(input, { min: s.min, max: s.max, step: s.step, value: s.value.toFixed(2) });
  }
  robotChanged();
}

function robotChanged() {
  const r = robotInfo($("#robot").value);
  $("#robot-summary").textContent = r.summary || "";
  $("#tl-hint").textContent = `${r.name} reaches steps up to ${r.reach.toFixed(2)} m (twice its leg length).`;
  $("#torque-limit").placeholder = fmt(r.torque_limit);
  $("#friction").placeholder = fmt(r.friction);
}

function solveRequest() {
  const request = {
    robot: $("#robot").value,
    scheme: $("#scheme").value,
    step_length: Number($("#tl").value),
    cost: ($("input[name=cost]:checked") || {}).value,
  };
  const style = $("#style").value;
  if (style) request.style = style; // the label's recipe replaces the cost
  const torque = $("#torque-limit").value.trim();
  const friction = $("#friction").value.trim();
  if (torque) request.torque_limit = Number(torque);
  if (friction) request.friction = Number(friction);
  return request;
}

async function solve() {
  if (state.inflight) {
    state.pending = true; // solved when the running one is done: the newest parameters win
    return;
  }
  showError($("#param-error"), "");
  const request = solveRequest();
  const jobState = $("#job-state");
  let job;
  try {
    job = await api("POST", "/api/solve", request);
  } catch (err) {
    showError($("#param-error"), err.message);
    jobState.textContent = "";
    jobState.classList.remove("busy");
    return;
  }
  state.inflight = job.id;
  jobState.classList.add("busy");
  try {
    while (job.state === "queued" || job.state === "running") {
      jobState.textContent = progressText(job);
      await new Promise((r) => setTimeout(r, POLL_MS));
      job = await api("GET", `/api/jobs/${job.id}`);
    }
    if (job.state === "error") throw new Error(`the solve failed: ${job.error}`);
    const gait = await api("GET", `/api/gaits/${job.gait_id}`);
    gait.job = job;
    setCurrent(gait);
    const s = job.summary;
    jobState.textContent = `${s.success ? "solved" : "did not converge"} in ${job.elapsed.toFixed(2)} s (${job.start} start, ${s.iterations} iterations)`;
  } catch (err) {
    showError($("#param-error"), err.message);
    jobState.textContent = "";
  } finally {
    jobState.classList.remove("busy");
    state.inflight = null;
    if (state.pending) {
      state.pending = false;
      solve();
    }
  }
}

// What a running solve is doing, from the job's progress (Job.hear in viz/studio/app.py).
function progressText(job) {
  const head = `${job.state === "queued" ? "queued" : "solving"}… ${job.elapsed.toFixed(1)} s`;
  const p = job.progress;
  if (!p || !p.solve) return head;
  const parts = [head, `solve ${p.solve} on ${p.intervals}×${p.degree} intervals, IPOPT iteration ${p.iteration}`];
  if (p.round) parts.push(`refinement round ${p.round} done`);
  if (p.max_state_error !== null && p.max_state_error !== undefined) {
    parts.push(`state error ${p.max_state_error.toExponential(1)}${p.verified ? " (verified)" : ""}`);
  }
  return parts.join(" · ");
}

// --- the current gait ------------------------------------------------------------------------
function describe(gait) {
  if (gait.source.kind === "library") return `library gait #${gait.source.library_id}`;
  return `solve ${gait.source.job}`;
}

function badge(summary) {
  let text = "CONVERGED";
  if (!summary.success) text = /infeasible/i.test(summary.status) ? "INFEASIBLE" : "NOT CONVERGED";
  return el("span", { class: `badge ${summary.success ? "ok" : "bad"}`, title: summary.status, text });
}

function verifiedBadge(summary) {
  if (summary.verified === null || summary.verified === undefined) {
    return el("span", { class: "badge", title: "this gait was never held to a tolerance", text: "NOT VERIFIED AT A TOLERANCE" });
  }
  const why = (summary.verified_reasons || []).join("; ");
  const text = summary.verified ? `VERIFIED ${fmt(summary.tolerance, 1)}` : `NOT VERIFIED ${fmt(summary.tolerance, 1)}`;
  return el("span", { class: `badge verified ${summary.verified ? "ok" : "bad"}`, title: why || `max state error ${fmt(summary.max_state_error, 3)}`, text });
}

function setCurrent(gait) {
  state.current = gait;
  const s = gait.summary;
  const line = $("#status-line");
  line.dataset.gaitId = gait.id;
  line.replaceChildren(
    badge(s),
    el("span", {
      text: `${s.robot} · TL ${fixed(s.step_length, 3)} m · T ${fixed(s.step_time, 4)} s · ${fixed(s.speed, 3)} m/s · ${s.cost_name} · ${describe(gait)}`,
    })
  );
  renderResultCard(gait);
  for (const slot of $$(".banner-slot")) slot.replaceChildren(banner(gait));
  $("#png-link").href = gait.urls.plots_png;
  $("#png-link").hidden = false;
  const visible = document.body.dataset.tab;
  if (visible === "results") renderPlots();
  // The animation loads now even when its tab is hidden, so it is ready when opened.
  loadAnimation();
}

function banner(gait) {
  const s = gait.summary;
  if (!s.success) {
    return el("div", {
      class: "banner bad",
      id: "infeasible-banner",
      text: `Not a valid gait: IPOPT returned ${s.status} (success = false) after ${s.iterations} iterations. What is shown is the solver's last iterate.`,
    });
  }
  return el("div", {
    class: "banner info",
    text: `${s.robot}, TL = ${fixed(s.step_length, 3)} m, T = ${fixed(s.step_time, 4)} s, cost ${s.cost_name} (${s.scheme}) — ${describe(gait)}`,
  });
}

const RESULT_ROWS = [
  ["Gait", null],
  ["robot", "Robot", (g) => g.summary.robot],
  ["scheme", "Scheme", (g) => `${g.summary.scheme} (${g.spec.intervals} intervals)`],
  ["step_length", "Step length TL", (g) => g.summary.step_length, (v) => `${fixed(v, 3)} m`],
  ["cost_name", "Cost", (g) => g.summary.cost_name],
  ["step_time", "Step time T", (g) => g.summary.step_time, (v) => `${fixed(v, 4)} s`],
  ["speed", "Speed", (g) => g.summary.speed, (v) => `${fixed(v, 4)} m/s`],
  ["cadence", "Cadence", (g) => g.metrics && g.metrics.cadence, (v) => `${fmt(v, 4)} steps/min`],
  ["cost", "Objective", (g) => g.summary.cost, (v) => fmt(v, 6)],
  ["Solver", null],
  ["status", "Status", (g) => g.summary.status],
  ["success", "Success", (g) => g.summary.success],
  ["iterations", "Iterations", (g) => g.summary.iterations],
  ["solve_seconds", "IPOPT time", (g) => g.summary.solve_seconds, (v) => `${fixed(v * 1000, 1)} ms`],
  ["start", "Initial guess", (g) => (g.source.start ? g.source.start : g.source.kind)],
  ["Verification", null],
  ["max_state_error", "Max state error", (g) => g.summary.max_state_error, (v) => fmt(v, 3)],
  ["periodicity_error", "Periodicity error", (g) => g.summary.periodicity_error, (v) => fmt(v, 3)],
  ["max_violation", "Max violation", (g) => g.summary.max_violation, (v) => fmt(v, 3)],
  ["impact_valid", "Impact valid", (g) => g.summary.impact_valid],
  ["verified", "Verified", (g) => g.summary, (s) => verifiedText(s)],
  ["mesh", "Mesh", (g) => g.summary, (s) => `${s.intervals} intervals, degree ${s.degree}${s.smoothing ? `, smoothing ${fmt(s.smoothing, 1)}` : ""}`],
  ["Metrics", null],
  ["peak_torque", "Peak torque", (g) => g.metrics && g.metrics.peak_torque, (v) => `${fmt(v, 4)} N m`],
  ["rms_torque", "RMS torque", (g) => g.metrics && g.metrics.rms_torque, (v) => `${fmt(v, 4)} N m`],
  ["cost_of_transport", "Cost of transport", (g) => g.metrics && g.metrics.cost_of_transport, (v) => fmt(v, 4)],
  ["peak_friction_usage", "Friction needed", (g) => g.metrics && g.metrics.peak_friction_usage, (v, g) => `μ ≥ ${fmt(v, 3)} (limit ${fmt(g.limits.friction)})`],
  ["swing_peak_height", "Swing peak height", (g) => g.metrics && g.metrics.swing_peak_height, (v) => `${fmt(v, 3)} m`],
  ["impact_loss", "Impact energy loss", (g) => g.metrics && g.metrics.impact_loss, (v) => `${fmt(v, 4)} J`],
];

function renderResultCard(gait) {
  const groups = [];
  let rows = null;
  for (const [key, label, get, show] of RESULT_ROWS) {
    if (label === null) {
      rows = [];
      groups.push(el("div", { class: "kv-group" }, el("h3", { text: key }), el("table", { class: "kv" }, el("tbody", {}, ...[]))));
      groups[groups.length - 1].rows = rows;
      continue;
    }
    const value = get(gait);
    const text = show ? show(value, gait) : fmt(value);
    rows.push(
      el("tr", {}, el("th", { text: label }), el("td", {
        "data-key": key,
        "data-value": value === null || value === undefined ? "" : String(value),
        text,
      }))
    );
  }
  for (const g of groups) $("tbody", g).append(...g.rows);
  const children = [el("h2", {}, "Result ", badge(gait.summary), " ", verifiedBadge(gait.summary))];
  if (!gait.summary.success) children.push(banner(gait));
  children.push(el("div", { class: "kv-grid", id: "result-table" }, ...groups));
  children.push(styleSection(gait), keepSection(gait));
  $("#result-card").replaceChildren(...children);
}

// Style scores: only a verified gait has them (the server says why not otherwise).
function styleSection(gait) {
  const st = gait.styles || {};
  const box = el("div", { class: "kv-group", id: "result-styles" }, el("h3", { text: "Style" }));
  if (st.note) {
    box.append(el("p", { class: "muted", id: "styles-note", text: st.note }));
    return box;
  }
  const asked = gait.source.style;
  const line = el("p", { id: "style-verdict", "data-verdict": st.verdict, text: st.describe });
  box.append(line);
  if (asked) {
    const met = st.label === asked;
    box.append(el("p", { class: met ? "" : "error", id: "style-asked", "data-met": String(met), text: met ? `asked for ${asked}: met` : `asked for ${asked}: missed (${st.describe})` }));
  }
  const rows = Object.entries(st.scores)
    .sort((a, b) => b[1] - a[1])
    .map(([name, score]) => el("tr", {}, el("th", { text: name }), el("td", { "data-key": `style-${name}`, "data-value": String(score), text: fixed(score, 2) })));
  box.append(el("table", { class: "kv" }, el("tbody", {}, ...rows)));
  return box;
}

// Download the gait, or add it to a library in the studio's library directories.
function keepSection(gait) {
  const box = el("div", { class: "kv-group", id: "result-keep" }, el("h3", { text: "Keep" }));
  box.append(
    el("p", {},
      el("a", { id: "download-npz", href: gait.urls.npz, download: "", text: "gait (.npz)" }), " · ",
      el("a", { id: "download-csv", href: gait.urls.csv, download: "", text: "trajectories (.csv)" })
    )
  );
  if (!gait.summary.success || !state.options.library_available) return box;
  const path = el("input", { type: "text", id: "add-path", placeholder: "/path/to/gaits.sqlite", spellcheck: "false", value: state.lib.path || state.options.library || "" });
  const create = el("input", { type: "checkbox", id: "add-create" });
  const status = el("span", { id: "add-status", class: "muted", "aria-live": "polite" });
  const button = el("button", { type: "button", id: "add-library", text: "Add to library" });
  button.addEventListener("click", async () => {
    status.textContent = "adding…";
    try {
      const r = await api("POST", "/api/library/add", { gait: gait.id, path: path.value.trim(), create: create.checked });
      status.textContent = r.added ? `added as gait #${r.id} (${r.count} in ${r.path})` : `already there as gait #${r.id} (${r.path})`;
      status.className = "muted";
    } catch (err) {
      status.textContent = err.message;
      status.className = "error";
    }
  });
  box.append(el("p", {}, path), el("p", {}, el("label", { class: "inline" }, create, " create the file if missing"), " ", button), status);
  return box;
}

// --- animation -------------------------------------------------------------------------------
function loadAnimation() {
  const gait = state.current;
  const frame = $("#anim-frame");
  if (!gait) return;
  $("#anim-empty").hidden = true;
  $("#anim-open").href = gait.urls.animation;
  $("#anim-open").hidden = false;
  if (frame.dataset.src === gait.urls.animation) return;
  frame.dataset.src = gait.urls.animation;
  frame.dataset.loaded = "";
  $("#anim-loading").hidden = false;
  frame.hidden = false;
  frame.onload = () => {
    if (frame.dataset.src !== gait.urls.animation) return;
    frame.dataset.loaded = gait.id;
    $("#anim-loading").hidden = true;
  };
  frame.src = gait.urls.animation;
}

// --- plots -----------------------------------------------------------------------------------
function niceTicks(lo, hi, n = 5) {
  if (!(hi > lo)) {
    const d = Math.abs(lo) > 0 ? Math.abs(lo) * 0.1 : 1;
    lo -= d;
    hi += d;
  }
  const raw = (hi - lo) / n;
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 2.5, 5, 10].map((m) => m * mag).find((s) => s >= raw);
  const start = Math.floor(lo / step) * step;
  const end = Math.ceil(hi / step) * step;
  const ticks = [];
  for (let k = 0; start + k * step <= end + step * 1e-9; k++) {
    const v = Math.round((start + k * step) / step) * step;
    ticks.push(Math.abs(v) < step * 1e-9 ? 0 : Number(v.toPrecision(12)));
  }
  return { lo: start, hi: end, ticks };
}

const SVG = "http://www.w3.org/2000/svg";
function svg(tag, attrs = {}) {
  const node = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  return node;
}

/* One chart: series share the gait's times; limits are dashed; hover shows every value. */
function plotBox(container, id, title, note) {
  const box = el("div", { class: "plot", "data-panel": id });
  box.append(el("h3", {}, title, note ? el("span", { class: "note", text: note }) : null));
  container.append(box);
  return box;
}

function chart(box, { id, title, ylabel, x, series, markers = [], impact }) {
  const W = Math.max(360, box.clientWidth - 16);
  const H = 240;
  const m = { l: 58, r: 14, t: 8, b: 34 };
  const root = svg("svg", { viewBox: `0 0 ${W} ${H}`, role: "img", "aria-label": title });
  box.append(root);
  const ranged = series.filter((s) => !s.noRange).flatMap((s) => s.y.filter(Number.isFinite));
  for (const mk of markers) if (Number.isFinite(mk.y)) ranged.push(mk.y);
  let ylo = Math.min(...ranged);
  let yhi = Math.max(...ranged);
  if (!ranged.length) [ylo, yhi] = [-1, 1];
  const pad = (yhi - ylo) * 0.06;
  const yt = niceTicks(ylo - pad, yhi + pad);
  const xt = niceTicks(x[0], x[x.length - 1], 6);
  const xlo = x[0];
  const xhi = impact !== undefined ? Math.max(x[x.length - 1], impact) : x[x.length - 1];
  const sx = (v) => m.l + ((v - xlo) / (xhi - xlo || 1)) * (W - m.l - m.r);
  const sy = (v) => m.t + (1 - (v - yt.lo) / (yt.hi - yt.lo)) * (H - m.t - m.b);
  const clipId = `clip-${id}-${Math.random().toString(36).slice(2, 8)}`;
  const defs = svg("defs");
  const clip = svg("clipPath", { id: clipId });
  clip.append(svg("rect", { x: m.l, y: m.t, width: W - m.l - m.r, height: H - m.t - m.b }));
  defs.append(clip);
  root.append(defs);

  const grid = svg("g", { class: "grid" });
  const axis = svg("g", { class: "axis" });
  for (const v of yt.ticks) {
    grid.append(svg("line", { x1: m.l, x2: W - m.r, y1: sy(v), y2: sy(v) }));
    const t = svg("text", { x: m.l - 6, y: sy(v) + 4, "text-anchor": "end" });
    t.textContent = fmt(v, 3);
    axis.append(t);
  }
  for (const v of xt.ticks) {
    if (v < xlo - 1e-12 || v > xhi + 1e-12) continue;
    grid.append(svg("line", { x1: sx(v), x2: sx(v), y1: m.t, y2: H - m.b }));
    const t = svg("text", { x: sx(v), y: H - m.b + 15, "text-anchor": "middle" });
    t.textContent = fmt(v, 3);
    axis.append(t);
  }
  axis.append(svg("path", { d: `M${m.l},${m.t}V${H - m.b}H${W - m.r}`, fill: "none" }));
  const xl = svg("text", { x: (m.l + W - m.r) / 2, y: H - 4, "text-anchor": "middle" });
  xl.textContent = "time [s]";
  const yl = svg("text", { x: 12, y: (m.t + H - m.b) / 2, "text-anchor": "middle", transform: `rotate(-90 12 ${(m.t + H - m.b) / 2})` });
  yl.textContent = ylabel;
  axis.append(xl, yl);
  root.append(grid, axis);

  const plotArea = svg("g", { "clip-path": `url(#${clipId})` });
  if (impact !== undefined) {
    plotArea.append(svg("line", { x1: sx(impact), x2: sx(impact), y1: m.t, y2: H - m.b, stroke: "#666", "stroke-dasharray": "2 3", "data-role": "impact" }));
    const it = svg("text", { x: sx(impact) - 4, y: m.t + 12, "text-anchor": "end" });
    it.textContent = "impact";
    plotArea.append(it);
  }
  for (const s of series) {
    const d = s.y.map((v, i) => `${i ? "L" : "M"}${sx(x[i]).toFixed(1)},${sy(v).toFixed(1)}`).join("");
    plotArea.append(svg("path", {
      d, fill: "none", stroke: s.color, "stroke-width": s.width || 1.8,
      "stroke-dasharray": s.dash || "", "data-series": s.name, "data-role": s.role || "data",
    }));
  }
  for (const mk of markers) {
    plotArea.append(svg("circle", { cx: sx(mk.x), cy: sy(mk.y), r: 4, fill: "#fff", stroke: mk.color, "stroke-width": 1.5, "data-role": "v_plus" }));
  }
  root.append(plotArea);

  // Legend, top-left inside the axes.
  const legend = svg("g", { transform: `translate(${m.l + 8},${m.t + 6})` });
  let lx = 0;
  for (const s of series.filter((s) => !s.noLegend)) {
    legend.append(svg("line", { x1: lx, x2: lx + 16, y1: 6, y2: 6, stroke: s.color, "stroke-width": 2, "stroke-dasharray": s.dash || "" }));
    const t = svg("text", { x: lx + 20, y: 10 });
    t.textContent = s.name;
    legend.append(t);
    lx += 28 + 6.2 * s.name.length;
  }
  const lbg = svg("rect", { x: m.l + 4, y: m.t + 3, width: lx + 4, height: 18, fill: "rgba(255,255,255,0.85)", rx: 3 });
  root.append(lbg, legend);

  // Hover: nearest point in time, a crosshair and the values of every series there.
  const cross = svg("line", { y1: m.t, y2: H - m.b, stroke: "#333", "stroke-width": 1, visibility: "hidden" });
  const dots = svg("g", { visibility: "hidden" });
  root.append(cross, dots);
  const tip = el("div", { class: "tooltip", hidden: true });
  box.append(tip);
  const overlay = svg("rect", { x: m.l, y: m.t, width: W - m.l - m.r, height: H - m.t - m.b, fill: "transparent", "data-role": "hover" });
  root.append(overlay);
  overlay.addEventListener("mousemove", (ev) => {
    const r = root.getBoundingClientRect();
    const px = ((ev.clientX - r.left) / r.width) * W;
    const t = xlo + ((px - m.l) / (W - m.l - m.r)) * (xhi - xlo);
    let i = 0;
    for (let k = 1; k < x.length; k++) if (Math.abs(x[k] - t) < Math.abs(x[i] - t)) i = k;
    cross.setAttribute("x1", sx(x[i]));
    cross.setAttribute("x2", sx(x[i]));
    cross.setAttribute("visibility", "visible");
    dots.replaceChildren(...series.filter((s) => !s.noLegend).map((s) => svg("circle", { cx: sx(x[i]), cy: sy(s.y[i]), r: 3, fill: s.color })));
    dots.setAttribute("visibility", "visible");
    tip.replaceChildren(el("div", { text: `t = ${x[i].toFixed(4)} s` }));
    for (const s of series.filter((s) => !s.noLegend)) {
      const sw = el("i");
      sw.style.background = s.color;
      tip.append(el("div", {}, sw, `${s.name}: ${fmt(s.y[i], 4)}`));
    }
    tip.hidden = false;
    const bx = box.getBoundingClientRect();
    const left = ev.clientX - bx.left + 14;
    tip.style.left = `${Math.min(left, bx.width - tip.offsetWidth - 6)}px`;
    tip.style.top = `${ev.clientY - bx.top + 10}px`;
  });
  overlay.addEventListener("mouseleave", () => {
    cross.setAttribute("visibility", "hidden");
    dots.setAttribute("visibility", "hidden");
    tip.hidden = true;
  });
  return box;
}

const column = (rows, k) => rows.map((r) => r[k]);
const constant = (n, v) => new Array(n).fill(v);

function renderPlots() {
  const gait = state.current;
  const container = $("#plots");
  if (!gait || container.offsetParent === null) return; // drawn when the tab is shown
  if (container.dataset.gaitId === gait.id && container.dataset.width === String(container.clientWidth)) return;
  container.replaceChildren();
  container.dataset.gaitId = gait.id;
  container.dataset.width = String(container.clientWidth);
  const tr = gait.trajectories;
  const x = tr.times;
  const n = x.length;
  const T = x[n - 1];
  const rb = gait.robot;
  const limit = gait.limits.torque;

  // Control inputs with ± torque limit (kept on scale only when it is near the torques).
  const u = rb.actuated.map((name, k) => ({ name, y: column(tr.u, k), color: COLOURS[k % COLOURS.length] }));
  const umax = Math.max(...u.flatMap((s) => s.y.map(Math.abs)));
  const onScale = limit <= 1.5 * umax;
  const uLimits = [1, -1].map((sign) => ({
    name: `±${fmt(limit)} N m limit`, y: constant(n, sign * limit), color: LIMIT, dash: "6 4", width: 1.2,
    noRange: !onScale, noLegend: sign < 0 || !onScale, role: "torque_limit",
  }));
  const charts = [];
  charts.push({
    id: "torque", title: "Control inputs: joint torques", ylabel: "torque [N m]", x, impact: T,
    series: [...u, ...(onScale ? uLimits : [])],
    note: onScale ? null : `limit ±${fmt(limit)} N m, off scale`,
  });

  const q = rb.joints.map((i, c) => ({ name: rb.coordinates[i], y: column(tr.q, i + rb.q_shift), color: COLOURS[c % COLOURS.length] }));
  charts.push({ id: "position", title: "States: joint positions", ylabel: "position [rad]", x, impact: T, series: q });

  const v = rb.joints.map((i, c) => ({ name: rb.coordinates[i], y: column(tr.v, i), color: COLOURS[c % COLOURS.length] }));
  const vplus = rb.joints.map((i, c) => ({ x: T, y: tr.v_plus[i], color: COLOURS[c % COLOURS.length] }));
  charts.push({ id: "velocity", title: "States: joint velocities (○ after impact)", ylabel: "velocity [rad/s]", x, impact: T, series: v, markers: vplus });

  if (rb.base.length) {
    const base = [];
    rb.base.forEach((i, c) => {
      if (!rb.q_shift) base.push({ name: rb.coordinates[i], y: column(tr.q, i), color: COLOURS[c % COLOURS.length] });
      base.push({ name: `${rb.coordinates[i]} rate`, y: column(tr.v, i), color: COLOURS[c % COLOURS.length], dash: "5 3" });
    });
    charts.push({ id: "base", title: "States: base position and velocity", ylabel: "base [m, m/s]", x, impact: T, series: base });
  }

  const axes = rb.contact_axes;
  const normal = column(tr.lam, axes.length - 1);
  const forces = axes.map((a, k) => ({
    name: `F_${a} (${k === axes.length - 1 ? "normal" : "tangential"})`, y: column(tr.lam, k), color: COLOURS[k % COLOURS.length],
  }));
  if (axes.length > 2) {
    forces.push({ name: "|F_T|", y: tr.lam.map((r) => Math.hypot(...r.slice(0, -1))), color: "#444" });
  }
  const mu = gait.limits.friction;
  const bounds = [1, -1].map((sign) => ({
    name: `±μ F_N (μ = ${fmt(mu)})`, y: normal.map((f) => sign * mu * f), color: LIMIT, dash: "6 4", width: 1.2,
    noLegend: sign < 0, role: "friction_bound",
  }));
  charts.push({ id: "force", title: "Ground reaction force on the stance foot", ylabel: "force [N]", x, impact: T, series: [...forces, ...bounds] });
  // Lay out every box first, so that each chart is drawn at its final width.
  const boxes = charts.map((c) => plotBox(container, c.id, c.title, c.note));
  charts.forEach((c, k) => chart(boxes[k], c));
}

// --- library ---------------------------------------------------------------------------------
const LIB_COLUMNS = [
  ["id", "id", (e) => e.id, String],
  ["robot", "robot", (e) => e.robot, String, "text"],
  ["cost_name", "cost", (e) => e.cost_name, String, "text"],
  ["scheme", "scheme", (e) => e.scheme, String, "text"],
  ["step_length", "TL [m]", (e) => e.step_length, (v) => fixed(v, 3)],
  ["step_time", "T [s]", (e) => e.metrics.step_time, (v) => fixed(v, 4)],
  ["speed", "speed [m/s]", (e) => e.metrics.speed, (v) => fixed(v, 3)],
  ["objective", "objective", (e) => e.objective, (v) => fmt(v, 5)],
  ["cost_of_transport", "CoT", (e) => e.metrics.cost_of_transport, (v) => fmt(v, 3)],
  ["peak_torque", "peak τ [N m]", (e) => e.metrics.peak_torque, (v) => fmt(v, 4)],
  ["status", "status", (e) => (e.success ? "ok" : e.status), String, "text"],
  ["verified", "verified", (e) => e, verifiedText, "text"],
];

// "yes" / "no" at the tolerance the gait was held to; older libraries: not held to one.
function verifiedText(e) {
  if (e.verified === null || e.verified === undefined) return "not at a tolerance";
  return `${e.verified ? "yes" : "NO"} (${fmt(e.tolerance, 1)})`;
}
const FIELD_LABELS = {
  step_length: "step length [m]", objective: "objective", iterations: "iterations", step_time: "step time [s]",
  speed: "speed [m/s]", cadence: "cadence [/min]", swing_peak_height: "swing peak [m]",
  swing_time_below_ground: "swing below ground [s]", swing_excursion: "swing excursion [m]",
  swing_reversals: "swing reversals", peak_torque: "peak torque [N m]", rms_torque: "RMS torque [N m]",
  cost_of_transport: "cost of transport", peak_normal_force: "peak F_N [N]",
  peak_friction_usage: "friction needed", impact_loss: "impact loss [J]",
};

async function openLibrary(path) {
  showError($("#lib-error"), "");
  let info;
  try {
    info = await api("POST", "/api/library/open", { path });
  } catch (err) {
    showError($("#lib-error"), err.message);
    return;
  }
  state.lib = { path: info.path, info, entries: [], A: null, B: null };
  $("#lib-path").value = info.path;
  const damaged = (info.damaged || []).map((d) => d.id);
  $("#lib-info").textContent = `${info.count} gaits (${info.successful} successful, ${info.verified} verified)` +
    (damaged.length ? `; skipped ${damaged.length} damaged (ids ${damaged.join(", ")}): see gaitopt library check` : "");
  const any = (values) => [el("option", { value: "", text: "any" }), ...values.map((v) => el("option", { value: v, text: v }))];
  $("#lib-robot").replaceChildren(...any(info.robots));
  $("#lib-cost").replaceChildren(...any(info.costs));
  const rows = [];
  for (const [name, range] of Object.entries(info.fields)) {
    if (!range) continue;
    rows.push(el("tr", { "data-field": name },
      el("td", { text: FIELD_LABELS[name] || name }),
      el("td", {}, el("input", { type: "number", step: "any", "data-bound": "lo", placeholder: fmt(range.min, 4), "aria-label": `${name} minimum` })),
      el("td", {}, el("input", { type: "number", step: "any", "data-bound": "hi", placeholder: fmt(range.max, 4), "aria-label": `${name} maximum` }))
    ));
  }
  $("#lib-ranges").replaceChildren(...rows);
  $("#compare").hidden = true;
  $("#lib-body").hidden = false;
  await queryLibrary();
  await loadStyleMap();
}

function libraryFilters() {
  const filters = {};
  for (const row of $$("#lib-ranges tr")) {
    const lo = $("input[data-bound=lo]", row).value.trim();
    const hi = $("input[data-bound=hi]", row).value.trim();
    if (lo || hi) filters[row.dataset.field] = [lo ? Number(lo) : null, hi ? Number(hi) : null];
  }
  const body = { path: state.lib.path, filters };
  if ($("#lib-robot").value) body.robot = $("#lib-robot").value;
  if ($("#lib-cost").value) body.cost = $("#lib-cost").value;
  if ($("#lib-success").checked) body.success = true;
  if ($("#lib-verified").checked) body.verified = true;
  return body;
}

async function queryLibrary() {
  showError($("#lib-error"), "");
  let result;
  try {
    result = await api("POST", "/api/library/query", libraryFilters());
  } catch (err) {
    showError($("#lib-error"), err.message);
    return;
  }
  state.lib.entries = result.entries;
  $("#lib-count").textContent = `${result.matched} of ${state.lib.info.count}${result.truncated ? ` (first ${result.entries.length} shown)` : ""}`;
  renderLibraryTable();
}

function renderLibraryTable() {
  const picked = (side, e) => state.lib[side] && state.lib[side].source.library_id === e.id;
  const head = el(
    "tr",
    {},
    el("th", { class: "text", text: "" }),
    ...LIB_COLUMNS.map(([, label, , , cls]) => el("th", { class: cls, text: label }))
  );
  const rows = state.lib.entries.map((e) => {
    const cur = state.current && state.current.source;
    const shown = cur && cur.library_id === e.id && cur.path === state.lib.path;
    const cls = [e.success ? "" : "failed", shown ? "shown" : ""].join(" ").trim() || null;
    const tr = el("tr", { "data-id": e.id, class: cls });
    const button = (action, text, onclick, extra = "") =>
      el("button", { type: "button", class: `small ${extra}`.trim(), "data-action": action, text, onclick });
    tr.append(
      el(
        "td",
        { class: "text actions-cell" },
        button("show", "Show", () => showLibraryGait(e.id), shown ? "picked" : ""),
        button("A", "A", () => pick("A", e.id), picked("A", e) ? "picked" : ""),
        button("B", "B", () => pick("B", e.id), picked("B", e) ? "picked" : "")
      )
    );
    for (const [, , get, show, c] of LIB_COLUMNS) tr.append(el("td", { class: c, text: show(get(e)) }));
    return tr;
  });
  $("#lib-table").replaceChildren(el("thead", {}, head), el("tbody", {}, ...rows));
}

// --- style map -------------------------------------------------------------------------------
const LABEL_COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#bcbd22"];
const NO_LABEL_COLOURS = { tie: "#737373", none: "#c7c7c7" };

async function loadStyleMap() {
  const box = $("#stylemap");
  state.lib.map = null;
  try {
    state.lib.map = await api("POST", "/api/library/stylemap", { path: state.lib.path });
  } catch (err) {
    $("#stylemap-info").textContent = "";
    box.replaceChildren(el("p", { class: "placeholder", text: err.message }));
    return;
  }
  const select = $("#stylemap-colour");
  select.replaceChildren(
    el("option", { value: "", text: "own label (best by a margin)" }),
    ...state.lib.map.labels.map((name) => el("option", { value: name, text: `${name} score` }))
  );
  renderStyleMap();
}

function renderStyleMap() {
  const map = state.lib.map;
  if (!map) return;
  const by = $("#stylemap-colour").value;
  const W = 560, H = 360, pad = 28;
  const xs = map.points.map((p) => p.x), ys = map.points.map((p) => p.y);
  const span = (v) => [Math.min(...v), Math.max(...v) + 1e-9];
  const [x0, x1] = span(xs), [y0, y1] = span(ys);
  const px = (x) => pad + ((x - x0) / (x1 - x0)) * (W - 2 * pad);
  const py = (y) => H - pad - ((y - y0) / (y1 - y0)) * (H - 2 * pad);
  const root = svg("svg", { viewBox: `0 0 ${W} ${H}`, width: "100%", style: "max-width: 640px; display: block", role: "img", "aria-label": "style map" });
  root.append(svg("rect", { x: pad / 2, y: pad / 2, width: W - pad, height: H - pad, fill: "none", stroke: "#ccc" }));
  for (const [text, attrs] of [["PC 1", { x: W / 2, y: H - 4, "text-anchor": "middle" }], ["PC 2", { x: 4, y: H / 2, "writing-mode": "tb" }]]) {
    const label = svg("text", { ...attrs, "font-size": 11, fill: "#666" });
    label.textContent = text;
    root.append(label);
  }
  // p.best is the gait's own label (best by a margin), "tie" or "none": those two are grey.
  const labelColour = (name) => (map.labels.includes(name) ? LABEL_COLOURS[map.labels.indexOf(name) % LABEL_COLOURS.length] : NO_LABEL_COLOURS[name]);
  for (const p of map.points) {
    const colour = by ? `hsl(${(1 - p.scores[by]) * 240}, 70%, 45%)` : labelColour(p.best);
    const dot = svg("circle", { cx: px(p.x), cy: py(p.y), r: 6, fill: colour, "data-id": p.id, "data-label": p.best, class: "map-point" });
    const t = svg("title");
    t.textContent = `gait #${p.id}: ${p.reason}, TL ${fixed(p.step_length, 2)} m, ${p.cost}`;
    dot.append(t);
    dot.addEventListener("click", () => showLibraryGait(p.id));
    root.append(dot);
  }
  const legend = by
    ? [el("span", { class: "muted", text: `colour: ${by} score, blue 0 → red 1` })]
    : [...map.labels, "tie", "none"].map((name) => el("span", { class: "legend", style: `color:${labelColour(name)}`, text: `● ${name} ` }));
  const [r1, r2] = map.explained.map((r) => Math.round(100 * r));
  $("#stylemap-info").textContent = `${map.points.length} verified gaits; PC1 ${r1} %, PC2 ${r2} % of variance`;
  $("#stylemap").replaceChildren(root, el("div", {}, ...legend));
}

async function loadLibraryGait(id) {
  return api("POST", "/api/library/gait", { path: state.lib.path, id });
}

async function showLibraryGait(id) {
  try {
    setCurrent(await loadLibraryGait(id));
    renderLibraryTable();
    toast(`library gait #${id} is shown in the Animation and Results tabs`);
  } catch (err) {
    showError($("#lib-error"), err.message);
  }
}

async function pick(side, id) {
  try {
    state.lib[side] = await loadLibraryGait(id);
  } catch (err) {
    showError($("#lib-error"), err.message);
    return;
  }
  renderLibraryTable();
  renderCompare();
}

const COMPARE_ROWS = [
  ["library id", (g) => g.source.library_id, String],
  ["robot", (g) => g.summary.robot, String],
  ["cost", (g) => g.summary.cost_name, String],
  ["scheme", (g) => g.summary.scheme, String],
  ["success", (g) => g.summary.success, fmt],
  ["step length TL [m]", (g) => g.summary.step_length, (v) => fixed(v, 3), true],
  ["step time T [s]", (g) => g.summary.step_time, (v) => fixed(v, 4), true],
  ["speed [m/s]", (g) => g.summary.speed, (v) => fixed(v, 4), true],
  ["objective", (g) => g.summary.cost, (v) => fmt(v, 5), true],
  ["peak torque [N m]", (g) => g.metrics && g.metrics.peak_torque, (v) => fmt(v, 4), true],
  ["RMS torque [N m]", (g) => g.metrics && g.metrics.rms_torque, (v) => fmt(v, 4), true],
  ["cost of transport", (g) => g.metrics && g.metrics.cost_of_transport, (v) => fmt(v, 4), true],
  ["friction needed", (g) => g.metrics && g.metrics.peak_friction_usage, (v) => fmt(v, 3), true],
  ["swing peak height [m]", (g) => g.metrics && g.metrics.swing_peak_height, (v) => fmt(v, 3), true],
  ["impact loss [J]", (g) => g.metrics && g.metrics.impact_loss, (v) => fmt(v, 4), true],
  ["max state error", (g) => g.summary.max_state_error, (v) => fmt(v, 3), false],
];

function renderCompare() {
  const { A, B } = state.lib;
  const box = $("#compare");
  box.hidden = !(A || B);
  for (const side of ["A", "B"]) {
    const g = state.lib[side];
    const wrap = $(`.compare-side[data-side=${side}]`);
    const frame = $("iframe", wrap);
    $("h3", wrap).textContent = g ? `${side}: library gait #${g.source.library_id} (${g.summary.cost_name}, TL ${fixed(g.summary.step_length, 3)} m)` : `${side}: pick a gait`;
    if (g && frame.dataset.src !== g.urls.animation) {
      frame.dataset.src = g.urls.animation;
      frame.dataset.loaded = "";
      frame.onload = () => (frame.dataset.loaded = g.id);
      frame.src = g.urls.animation;
    }
  }
  const head = el("tr", {}, el("th", { class: "text", text: "" }), el("th", { text: "A" }), el("th", { text: "B" }), el("th", { text: "B − A" }));
  const rows = COMPARE_ROWS.map(([label, get, show, numeric]) => {
    const a = A ? get(A) : null;
    const b = B ? get(B) : null;
    const diff = numeric && typeof a === "number" && typeof b === "number" ? b - a : null;
    return el("tr", { "data-row": label },
      el("td", { class: "text", text: label }),
      el("td", { "data-side": "A", text: A ? show(a) : "" }),
      el("td", { "data-side": "B", text: B ? show(b) : "" }),
      el("td", { text: diff === null ? "" : (diff > 0 ? "+" : "") + fmt(diff, 3) })
    );
  });
  $("#compare-table").replaceChildren(el("thead", {}, head), el("tbody", {}, ...rows));
}

// --- start -----------------------------------------------------------------------------------
function wire() {
  for (const b of $$("#tabs button")) b.addEventListener("click", () => selectTab(b.dataset.tab));
  const tl = $("#tl");
  const tlNumber = $("#tl-number");
  tl.addEventListener("input", () => (tlNumber.value = Number(tl.value).toFixed(2)));
  tlNumber.addEventListener("input", () => {
    if (tlNumber.value !== "") tl.value = tlNumber.value;
  });
  const auto = () => $("#auto-solve").checked && solve();
  tl.addEventListener("change", auto);
  tlNumber.addEventListener("change", () => {
    tlNumber.value = Number(tl.value).toFixed(2);
    auto();
  });
  $("#robot").addEventListener("change", () => {
    robotChanged();
    auto();
  });
  $("#scheme").addEventListener("change", auto);
  $("#costs").addEventListener("change", auto);
  $("#style").addEventListener("change", auto);
  $("#params").addEventListener("submit", (ev) => {
    ev.preventDefault();
    solve();
  });
  $("#lib-open").addEventListener("submit", (ev) => {
    ev.preventDefault();
    openLibrary($("#lib-path").value.trim());
  });
  $("#lib-filter").addEventListener("submit", (ev) => {
    ev.preventDefault();
    queryLibrary();
  });
  $("#stylemap-colour").addEventListener("change", renderStyleMap);
  $("#lib-reset").addEventListener("click", () => {
    for (const input of $$("#lib-ranges input")) input.value = "";
    $("#lib-robot").value = "";
    $("#lib-cost").value = "";
    queryLibrary();
  });
  let resize = null;
  window.addEventListener("resize", () => {
    clearTimeout(resize);
    resize = setTimeout(renderPlots, 150);
  });
}

async function start() {
  wire();
  selectTab("parameters");
  try {
    state.options = await api("GET", "/api/options");
  } catch (err) {
    showError($("#param-error"), err.message);
    return;
  }
  fillParameters(state.options);
  if (!state.options.library_available) {
    $("#lib-open").hidden = true;
    const p = $("#lib-unavailable");
    p.textContent = "The gait library is not available in this gaitopt installation yet (gaitopt.library.store is missing).";
    p.hidden = false;
  } else if (state.options.library) {
    $("#lib-path").value = state.options.library;
    openLibrary(state.options.library);
  }
  document.body.dataset.ready = "true";
}

start();
