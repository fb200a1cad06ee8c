/* The angle curves: every group of the angle dictionary is a row (subplot) of one figure,
 * each with its own legend; the rows share the time axis. The curves are SVG lines, so the
 * page needs no WebGL context for them: browsers keep only a few alive, and the 3D view
 * needs one.
 *
 * The whole table is in memory at full resolution, but a plot a thousand pixels wide
 * cannot show 60,000 samples: each curve is drawn as its min-max envelope, two samples (the
 * lowest and the highest, in frame order) per pixel column of the visible time window,
 * which keeps every peak and trough. Zooming in recomputes it for the new window, down to
 * single frames once the window holds fewer samples than twice the plot's width. */
import { CONFIG, Plotly, fixHeight, mark, setStatus } from "./common.js";
import { fetchUjib } from "./ujib.js";

const PALETTE = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf",
  "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22"];
const DASH = { flexion: "solid", abduction: "dash", deviation: "dash", axial: "dot",
  arm: "solid" };
const FILL_COLOUR = "rgba(255, 165, 0, 0.18)";
const ROW_PX = 250;
const GAP_PX = 56;
// Below this width (px) the legends take a larger share of the figure's width.
const NARROW_PX = 640;

/* Union of [start, stop) index runs, merged where they touch. */
export function mergeRuns(lists) {
  const all = [].concat(...lists).sort((a, b) => a[0] - b[0]);
  const out = [];
  for (const run of all) {
    const last = out[out.length - 1];
    if (last && run[0] <= last[1]) {
      last[1] = Math.max(last[1], run[1]);
    } else {
      out.push([run[0], run[1]]);
    }
  }
  return out;
}

function fillShapes(runs, time, dt) {
  return runs.map((r) => ({
    type: "rect", xref: "x", yref: "paper", y0: 0, y1: 1, layer: "below",
    x0: time[r[0]] - dt / 2, x1: time[Math.min(r[1], time.length) - 1] + dt / 2,
    fillcolor: FILL_COLOUR, line: { width: 0 },
  }));
}

/* The min-max envelope of y[i0:i1] in `buckets` pixel columns (all samples when few). */
export function envelope(time, y, i0, i1, buckets) {
  const n = i1 - i0;
  if (n <= 2 * buckets) return { x: time.subarray(i0, i1), y: y.subarray(i0, i1) };
  const xs = new Float32Array(3 * buckets);
  const ys = new Float32Array(3 * buckets);
  let k = 0;
  for (let b = 0; b < buckets; b++) {
    const start = i0 + Math.floor((b * n) / buckets);
    const stop = i0 + Math.floor(((b + 1) * n) / buckets);
    let lo = -1, hi = -1, gap = false;
    for (let i = start; i < stop; i++) {
      const v = y[i];
      if (v !== v) { gap = true; continue; }
      if (lo < 0 || v < y[lo]) lo = i;
      if (hi < 0 || v > y[hi]) hi = i;
    }
    if (lo < 0) { xs[k] = time[start]; ys[k] = NaN; k++; continue; }
    const first = Math.min(lo, hi), second = Math.max(lo, hi);
    xs[k] = time[first]; ys[k] = y[first]; k++;
    if (gap) { xs[k] = time[first]; ys[k] = NaN; k++; } // keep a missing stretch visible
    if (second !== first) { xs[k] = time[second]; ys[k] = y[second]; k++; }
  }
  return { x: xs.subarray(0, k), y: ys.subarray(0, k) };
}

function groupTraces(group, table, axis, legend) {
  const nFrames = table.header.shape[1];
  const time = table.data.subarray(0, nFrames);
  const rowOf = new Map(table.header.names.map((n, i) => [n, i + 1]));
  // Colour by joint and dash by kind (flexion, abduction, axial); the arm's angles all
  // have kind "arm", so there each angle gets its own colour.
  const colourKey = group.angles.every((a) => a.kind === "arm") ? "name" : "joint";
  const keys = [...new Set(group.angles.map((a) => a[colourKey]))];
  const traces = [];
  const runs = [];
  for (const angle of group.angles) {
    const row = rowOf.get(angle.name);
    if (row === undefined) continue;
    traces.push({
      type: "scatter", mode: "lines", name: angle.label, legend,
      xaxis: "x" + axis, yaxis: "y" + axis,
      full: table.data.subarray(row * nFrames, (row + 1) * nFrames),
      line: { width: 1.4, color: PALETTE[keys.indexOf(angle[colourKey]) % PALETTE.length],
        dash: DASH[angle.kind] || "solid" },
      hovertemplate: "%{y:.1f} " + angle.unit + "<extra>" + angle.label + "</extra>",
    });
    if (table.header.filled[angle.name]) runs.push(table.header.filled[angle.name]);
  }
  return { traces, runs: mergeRuns(runs), time };
}

/* Where the plots end and the legends start, as a fraction of the figure's width. */
function plotShare(width) {
  return width < NARROW_PX ? 0.6 : 0.8;
}

function widthLayout(rows, share) {
  const out = {};
  rows.forEach((_, i) => {
    const k = i === 0 ? "" : String(i + 1);
    out["xaxis" + k + ".domain"] = [0, share];
    out[(i === 0 ? "legend" : "legend" + (i + 1)) + ".x"] = share + 0.015;
  });
  return out;
}

function curvesFigure(meta, table, width) {
  const rows = [];
  for (const group of meta.groups) {
    const k = rows.length + 1;
    const built = groupTraces(group, table, k === 1 ? "" : k, k === 1 ? "legend" : "legend" + k);
    if (built.traces.length) rows.push({ group, built });
  }
  const height = rows.length * ROW_PX + (rows.length - 1) * GAP_PX + 60;
  const dt = 1 / table.header.rate_hz;
  const share = plotShare(width);
  const layout = {
    height, margin: { l: 56, r: 8, t: 30, b: 40 }, hovermode: "x unified",
    shapes: [], annotations: [], showlegend: true,
  };
  let top = 1;
  rows.forEach(({ group, built }, i) => {
    const k = i === 0 ? "" : String(i + 1);
    const span = ROW_PX / (height - 70);
    const gap = GAP_PX / (height - 70);
    const domain = [Math.max(0, top - span), top];
    top = domain[0] - gap;
    layout["xaxis" + k] = { anchor: "y" + k, domain: [0, share], zeroline: false,
      matches: i === 0 ? undefined : "x",
      title: i === rows.length - 1 ? { text: "time (s)" } : undefined };
    layout["yaxis" + k] = { anchor: "x" + k, domain, zeroline: true,
      zerolinecolor: "#ccc", title: { text: group.unit } };
    layout[i === 0 ? "legend" : "legend" + (i + 1)] = { x: share + 0.015, xanchor: "left",
      y: domain[1], yanchor: "top", yref: "paper", font: { size: 11 }, tracegroupgap: 2 };
    const n = built.runs.reduce((s, r) => s + r[1] - r[0], 0);
    layout.annotations.push({ xref: "paper", yref: "paper", x: 0, y: domain[1],
      yanchor: "bottom", xanchor: "left", showarrow: false, align: "left",
      text: "<b>" + group.title + "</b>" + (n ? "  <span style='color:#9a6200'>" + n +
        " frames use gap-filled markers (shaded)</span>" : ""), font: { size: 13 } });
    for (const shape of fillShapes(built.runs, built.time, dt)) {
      layout.shapes.push({ ...shape, xref: "x" + k, yref: "y" + k + " domain" });
    }
  });
  // The 3D view's frame, as a line across every row (moved by the frame slider).
  layout.shapes.push({ type: "line", xref: "x", yref: "paper", x0: 0, x1: 0, y0: 0, y1: 1,
    line: { color: "#d62728", width: 1 }, visible: false });
  return { rows, layout, traces: [].concat(...rows.map((r) => r.built.traces)) };
}

/* The frame-index window [i0, i1) of a time range (null: the whole trial). */
function frameWindow(table, range) {
  const n = table.header.shape[1];
  if (!range) return [0, n];
  const t0 = table.data[0];
  const rate = table.header.rate_hz;
  const i0 = Math.max(0, Math.floor((range[0] - t0) * rate));
  const i1 = Math.min(n, Math.ceil((range[1] - t0) * rate) + 1);
  return [Math.min(i0, n - 1), Math.max(i1, i0 + 1)];
}

function drawnData(fig, table, range, div) {
  const buckets = Math.max(200, Math.ceil(div.clientWidth * plotShare(div.clientWidth)));
  const [i0, i1] = frameWindow(table, range);
  const time = fig.rows[0].built.time;
  const xs = [], ys = [];
  for (const trace of fig.traces) {
    const e = envelope(time, trace.full, i0, i1, buckets);
    xs.push(e.x);
    ys.push(e.y);
  }
  return { x: xs, y: ys, decimated: i1 - i0 > 2 * buckets };
}

function sayResolution(div, d) {
  div.dataset.decimated = String(d.decimated);
  const el = document.getElementById("curves-resolution");
  if (!el) return;
  el.textContent = d.decimated
    ? "on screen each curve is its min–max envelope (the lowest and highest value per " +
      "pixel column, so no peak is lost); zoom in to see single frames."
    : "each curve is drawn from every frame.";
}

/* Redraw the envelopes for the visible window after every zoom or pan. */
function followZoom(div, fig, table) {
  let pending = null;
  div.on("plotly_relayout", (ev) => {
    let range;
    for (const key of Object.keys(ev)) {
      const m = /^xaxis\d*\.range\[0\]$/.exec(key);
      if (m) range = [ev[key], ev[key.replace("[0]", "[1]")]];
      else if (/^xaxis\d*\.range$/.test(key)) range = ev[key];
      else if (/^xaxis\d*\.autorange$/.test(key) && ev[key]) range = null;
    }
    if (range === undefined) return;
    if (pending) cancelAnimationFrame(pending);
    pending = requestAnimationFrame(() => {
      pending = null;
      const d = drawnData(fig, table, range, div);
      Plotly.restyle(div, { x: d.x, y: d.y });
      sayResolution(div, d);
    });
  });
}

/* Move the legends when the figure crosses the narrow width, either way. */
function followWidth(div, fig) {
  let share = plotShare(div.clientWidth);
  new ResizeObserver(() => {
    const now = plotShare(div.clientWidth);
    if (now === share) return;
    share = now;
    Plotly.relayout(div, widthLayout(fig.rows, share));
  }).observe(div);
}

/* What the curves offer the other sections: a time cursor, and the times clicked. */
class CurvesLink {
  constructor(div, cursorShape) {
    this.div = div;
    this.cursorShape = cursorShape;
    this.pending = null;
    this.listeners = [];
    div.on("plotly_click", (ev) => {
      if (!ev.points || !ev.points.length) return;
      for (const fn of this.listeners) fn(ev.points[0].x);
    });
  }

  /* Show the vertical line at time t (s) in every row. */
  showCursor(t) {
    if (this.pending) cancelAnimationFrame(this.pending);
    this.pending = requestAnimationFrame(() => {
      this.pending = null;
      const s = "shapes[" + this.cursorShape + "]";
      Plotly.relayout(this.div, { [s + ".x0"]: t, [s + ".x1"]: t, [s + ".visible"]: true });
    });
  }

  /* Call fn(t) with the time of every click on a curve. */
  onPick(fn) {
    this.listeners.push(fn);
  }
}

/* Load the angle table and draw it; the link to the curves, or null if it failed. */
export async function drawCurves(meta) {
  const status = document.getElementById("curves-status");
  const div = document.getElementById("plot-curves");
  setStatus(status, "Loading angles…");
  let table;
  try {
    table = await fetchUjib(meta.anglesUrl);
  } catch (err) {
    setStatus(status, "The angles could not be loaded: " + err.message, true);
    return null;
  }
  mark("anglesLoaded");
  setStatus(status, "");
  const fig = curvesFigure(meta, table, div.clientWidth);
  const d = drawnData(fig, table, null, div);
  const traces = fig.traces.map((t, i) => {
    const { full, ...rest } = t;
    return { ...rest, x: d.x[i], y: d.y[i] };
  });
  fixHeight(div, fig.layout.height);
  await Plotly.newPlot(div, traces, fig.layout, CONFIG);
  // Plotly has drawn when newPlot resolves; the next frame is when it is on screen.
  await new Promise((resolve) => requestAnimationFrame(() => resolve()));
  mark("firstCurve");
  sayResolution(div, d);
  div.dataset.groups = JSON.stringify(
    Object.fromEntries(fig.rows.map((r) => [r.group.key, r.built.traces.length])));
  followZoom(div, fig, table);
  followWidth(div, fig);
  document.getElementById("curves").dataset.ready = "true";
  return new CurvesLink(div, fig.layout.shapes.length - 1);
}
