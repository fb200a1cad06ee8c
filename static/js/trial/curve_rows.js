/* One row of the angle curves: the figure of one group of the angle dictionary (its traces,
 * its units axis, its legend on the right, its shaded gap-filled frames, the 3D view's
 * frame and the named events as vertical lines), built from what the page shows now: the
 * samples loaded, the time window, the legends' share of the width, the cursor and events.
 * curves.js draws the rows and keeps them together. */

const PALETTE = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf",
  "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22"];
const DASH = { flexion: "solid", abduction: "dash", deviation: "dash", axial: "dot",
  arm: "solid" };
const FILL_COLOUR = "rgba(255, 165, 0, 0.18)";
const CURSOR_COLOUR = "#d62728";
const EVENT_COLOUR = "#2e7d32";
// The height of every row's plot area (px), and the figure's margins around it: the last
// row's bottom margin also holds the time axis' title.
const ROW_PX = 250;
const MARGIN = { l: 56, r: 8, t: 8, b: 28 };
const LAST_BOTTOM = 46;
// Below this width (px) the legends take a larger share of the figure's width.
const NARROW_PX = 640;
// Plotly's default for linear axes ("hide past div") measures every tick label after it is
// drawn, a layout of the page each, to hide those that would cross the figure's edge; the
// margins keep the labels inside the figure, so they are drawn as they are.
const TICK_OVERFLOW = "allow";

/* Union of [start, stop) index runs, merged where they touch. */
function mergeRuns(lists) {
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

/* Where the plot ends and the legend starts, as a fraction of a figure `width` px wide. */
export function plotShare(width) {
  return width < NARROW_PX ? 0.6 : 0.8;
}

/* The rows of the groups that have angles in the result (`header.names`), in the angle
 * dictionary's order: {group, traces (without samples), names (of the angles, one per
 * trace), runs (of gap-filled frames, merged over the group's angles), filled (frames)}. */
export function buildRows(groups, header) {
  const present = new Set(header.names);
  const rows = [];
  for (const group of groups) {
    // Colour by joint and dash by kind (flexion, abduction, axial); the arm's angles all
    // have kind "arm", so there each angle gets its own colour.
    const colourKey = group.angles.every((a) => a.kind === "arm") ? "name" : "joint";
    const keys = [...new Set(group.angles.map((a) => a[colourKey]))];
    const traces = [], names = [], runs = [];
    for (const angle of group.angles) {
      if (!present.has(angle.name)) continue;
      names.push(angle.name);
      traces.push({
        type: "scatter", mode: "lines", name: angle.label,
        line: { width: 1.4, color: PALETTE[keys.indexOf(angle[colourKey]) % PALETTE.length],
          dash: DASH[angle.kind] || "solid" },
        hovertemplate: "%{y:.1f} " + angle.unit + "<extra>" + angle.label + "</extra>",
      });
      if (header.filled && header.filled[angle.name]) runs.push(header.filled[angle.name]);
    }
    if (!traces.length) continue;
    const merged = mergeRuns(runs);
    rows.push({ group, traces, names, runs: merged,
      filled: merged.reduce((s, r) => s + r[1] - r[0], 0) });
  }
  return rows;
}

/* The pixel height of a row's figure (the last one holds the time axis' title). */
export function rowHeight(last) {
  return ROW_PX + MARGIN.t + (last ? LAST_BOTTOM : MARGIN.b);
}

/* Shaded rectangles over the row's [start, stop) frame-index runs, then the cursor, then a
 * labelled dashed line per event (name -> time in s); frame index i is at i / rate s. */
export function rowShapes(row, rate, cursor, events) {
  const shapes = row.runs.map((r) => ({
    type: "rect", xref: "x", yref: "y domain", y0: 0, y1: 1, layer: "below",
    x0: (r[0] - 0.5) / rate, x1: (r[1] - 0.5) / rate,
    fillcolor: FILL_COLOUR, line: { width: 0 },
  }));
  shapes.push({ type: "line", xref: "x", yref: "y domain", x0: cursor ?? 0, x1: cursor ?? 0,
    y0: 0, y1: 1, line: { color: CURSOR_COLOUR, width: 1 }, visible: cursor !== null });
  for (const [name, t] of Object.entries(events)) {
    shapes.push({ type: "line", xref: "x", yref: "y domain", x0: t, x1: t, y0: 0, y1: 1,
      line: { color: EVENT_COLOUR, width: 1.5, dash: "dash" },
      label: { text: name, textangle: 0, textposition: "end", xanchor: "left",
        yanchor: "top", font: { size: 11, color: EVENT_COLOUR } } });
  }
  return shapes;
}

/* The index of the cursor among rowShapes' shapes. */
export function cursorIndex(row) {
  return row.runs.length;
}

/* The attributes that move the legend to the figure's `share` of the width. */
export function shareLayout(share) {
  return { "xaxis.domain": [0, share], "legend.x": share + 0.015 };
}

/* The layout of a row's figure for what the page shows now (`view`: range (s, or null for
 * the whole trial), share, cursor (s, or null), events). */
export function rowLayout(row, last, rate, view) {
  return {
    height: rowHeight(last),
    margin: { ...MARGIN, b: last ? LAST_BOTTOM : MARGIN.b },
    hovermode: "x unified", showlegend: true,
    xaxis: { domain: [0, view.share], zeroline: false, ticklabeloverflow: TICK_OVERFLOW,
      title: last ? { text: "time (s)" } : undefined,
      ...(view.range ? { range: view.range.slice(), autorange: false } : {}) },
    yaxis: { zeroline: true, zerolinecolor: "#ccc", ticklabeloverflow: TICK_OVERFLOW,
      title: { text: row.group.unit } },
    legend: { x: view.share + 0.015, xanchor: "left", y: 1, yanchor: "top", font: { size: 11 },
      tracegroupgap: 2 },
    shapes: rowShapes(row, rate, view.cursor, view.events),
  };
}

/* The row's traces with their samples (`series`: angle name -> {x, y}). */
export function rowTraces(row, series) {
  return row.traces.map((t, i) => {
    const d = series.get(row.names[i]);
    return { ...t, x: d.x, y: d.y };
  });
}

/* The time range (s) a plotly_relayout event sets on the x axis: [t0, t1], null for the
 * whole trial (autorange), undefined if the event leaves the x axis as it was. */
export function xRangeOf(ev) {
  let range;
  for (const key of Object.keys(ev)) {
    if (key === "xaxis.range[0]") range = [ev[key], ev["xaxis.range[1]"]];
    else if (key === "xaxis.range") range = ev[key];
    else if (key === "xaxis.autorange" && ev[key]) range = null;
  }
  return range === undefined || range === null ? range : [Number(range[0]), Number(range[1])];
}

/* Whether two ranges of xRangeOf are the same window. */
export function sameRange(a, b) {
  if (a === null || b === null) return a === b;
  return a[0] === b[0] && a[1] === b[1];
}
