/* The repetitions of the trial's task overlaid, with their mean and ± 1 SD. Each
 * repetition comes resampled by the server to 0..100 % of its duration. */
import { CONFIG, Plotly, fixHeight, setStatus } from "./common.js";
import { fetchUjib } from "./ujib.js";

const REP_POINTS = 101;
const HEIGHT_PX = 320;

/* Mean and sample SD per point across curves, ignoring missing samples. */
export function meanSd(curves) {
  const mean = new Float32Array(REP_POINTS);
  const sd = new Float32Array(REP_POINTS);
  for (let i = 0; i < REP_POINTS; i++) {
    let n = 0, s = 0, ss = 0;
    for (const c of curves) {
      if (!Number.isNaN(c[i])) { n++; s += c[i]; ss += c[i] * c[i]; }
    }
    mean[i] = n ? s / n : NaN;
    sd[i] = n > 1 ? Math.sqrt(Math.max(0, (ss - (s * s) / n) / (n - 1))) : NaN;
  }
  return { mean, sd };
}

function angleRow(table, name) {
  const i = table.header.names.indexOf(name);
  if (i < 0) return null;
  const n = table.header.shape[1];
  return table.data.subarray(i * n, (i + 1) * n);
}

function figure(meta, tables, angle) {
  const pct = Array.from({ length: REP_POINTS }, (_, i) => i);
  const curves = [];
  const traces = [];
  meta.repetitions.forEach((rep, k) => {
    const c = angleRow(tables[k], angle.name);
    if (!c) return;
    curves.push(c);
    traces.push({ type: "scatter", mode: "lines", x: pct, y: c, name: rep.label,
      line: { width: rep.current ? 2 : 1, color: rep.current ? "#1f77b4" : "#9bb" },
      hovertemplate: "%{y:.1f} " + angle.unit + "<extra>" + rep.label + "</extra>" });
  });
  const { mean, sd } = meanSd(curves);
  const upper = mean.map((m, i) => m + sd[i]);
  const lower = mean.map((m, i) => m - sd[i]);
  traces.push({ type: "scatter", mode: "lines", x: pct, y: upper, name: "mean + SD",
    line: { width: 0 }, hoverinfo: "skip", showlegend: false });
  traces.push({ type: "scatter", mode: "lines", x: pct, y: lower, name: "mean ± SD",
    fill: "tonexty", fillcolor: "rgba(214, 39, 40, 0.15)", line: { width: 0 },
    hoverinfo: "skip" });
  traces.push({ type: "scatter", mode: "lines", x: pct, y: mean, name: "mean",
    line: { width: 2.5, color: "#d62728" },
    hovertemplate: "%{y:.1f} " + angle.unit + "<extra>mean</extra>" });
  const layout = {
    margin: { l: 56, r: 12, t: 8, b: 40 }, height: HEIGHT_PX,
    xaxis: { title: { text: "% of the trial's duration" }, range: [0, 100] },
    yaxis: { title: { text: angle.label + " (" + angle.unit + ")" } },
    legend: { x: 1.01, xanchor: "left", font: { size: 11 }, traceorder: "normal" },
  };
  return { traces, layout };
}

export async function setUpRepetitions(meta) {
  const section = document.getElementById("repetitions");
  if (!section) return;
  const select = document.getElementById("rep-angle");
  const div = document.getElementById("plot-repetitions");
  const status = document.getElementById("rep-status");
  const angles = new Map();
  for (const group of meta.groups) {
    for (const a of group.angles) angles.set(a.name, a);
  }
  setStatus(status, "Loading the repetitions…");
  let tables;
  try {
    tables = await Promise.all(meta.repetitions.map((r) => fetchUjib(r.normalisedUrl)));
  } catch (err) {
    setStatus(status, "The repetitions could not be loaded: " + err.message, true);
    return;
  }
  setStatus(status, "");
  fixHeight(div, HEIGHT_PX);
  function draw() {
    const { traces, layout } = figure(meta, tables, angles.get(select.value));
    Plotly.react(div, traces, layout, CONFIG).then(() => {
      div.dataset.traces = String(traces.length);
    });
  }
  select.addEventListener("change", draw);
  draw();
}
