/* The trial page: angle curves by group, repetitions with mean and SD, a 3D marker view.
 *
 * The page carries a small JSON (#trial-meta): the angle dictionary's groups and labels,
 * the URLs of the binary data and the repetitions of the same task. The angle table comes
 * in one float32 response at full resolution (one row per curve, read as typed-array views,
 * no parsing); its download starts in the page head (static/js/ujib.js). The curves are
 * SVG lines of one figure, so the page needs no WebGL context for them: browsers keep
 * only a few alive, and the 3D view needs one. The repetitions (resampled by the server)
 * and the marker positions for the 3D view are fetched when their section comes near.
 */
"use strict";

(function () {
  const meta = JSON.parse(document.getElementById("trial-meta").textContent);
  const timing = (window.UJI_TIMING = { start: performance.now() });
  const PALETTE = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf",
    "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22"];
  const DASH = { flexion: "solid", abduction: "dash", deviation: "dash", axial: "dot",
    arm: "solid" };
  const CONFIG = { responsive: true, displaylogo: false,
    modeBarButtonsToRemove: ["select2d", "lasso2d"] };
  const FILL_COLOUR = "rgba(255, 165, 0, 0.18)";

  function mark(name) {
    timing[name] = performance.now() - timing.start;
    performance.mark("uji:" + name);
  }

  function setStatus(el, text, isError) {
    el.textContent = text;
    el.classList.toggle("error", Boolean(isError));
    el.hidden = !text;
  }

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

  function fillShapes(runs, time, dt) {
    return runs.map((r) => ({
      type: "rect", xref: "x", yref: "paper", y0: 0, y1: 1, layer: "below",
      x0: time[r[0]] - dt / 2, x1: time[Math.min(r[1], time.length) - 1] + dt / 2,
      fillcolor: FILL_COLOUR, line: { width: 0 },
    }));
  }

  /* ---- curves ------------------------------------------------------------------------ */

  /* Every group is a row (subplot) of one figure, each with its own legend; the rows share
   * the time axis. The whole table is in memory at full resolution, but a plot a thousand
   * pixels wide cannot show 60,000 samples: each curve is drawn as its min-max envelope,
   * two samples (the lowest and the highest, in frame order) per pixel column of the
   * visible time window, which keeps every peak and trough. Zooming in recomputes it for
   * the new window, down to single frames once the window holds fewer samples than twice
   * the plot's width. */
  const ROW_PX = 250;
  const GAP_PX = 56;
  const TRACE = "scatter";

  function envelope(time, y, i0, i1, buckets) {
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
        type: TRACE, mode: "lines", name: angle.label, legend: legend,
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

  function curvesFigure(table) {
    const rows = [];
    for (const group of meta.groups) {
      const k = rows.length + 1;
      const built = groupTraces(group, table, k === 1 ? "" : k, k === 1 ? "legend" : "legend" + k);
      if (built.traces.length) rows.push({ group, built });
    }
    const height = rows.length * ROW_PX + (rows.length - 1) * GAP_PX + 60;
    const dt = 1 / table.header.rate_hz;
    const layout = {
      height: height, margin: { l: 56, r: 8, t: 30, b: 40 }, hovermode: "x unified",
      shapes: [], annotations: [], showlegend: true,
    };
    let top = 1;
    rows.forEach(({ group, built }, i) => {
      const k = i === 0 ? "" : String(i + 1);
      const span = ROW_PX / (height - 70);
      const gap = GAP_PX / (height - 70);
      const domain = [Math.max(0, top - span), top];
      top = domain[0] - gap;
      layout["xaxis" + k] = { anchor: "y" + k, domain: [0, 0.8], zeroline: false,
        matches: i === 0 ? undefined : "x",
        title: i === rows.length - 1 ? { text: "time (s)" } : undefined };
      layout["yaxis" + k] = { anchor: "x" + k, domain: domain, zeroline: true,
        zerolinecolor: "#ccc", title: { text: group.unit } };
      layout[i === 0 ? "legend" : "legend" + (i + 1)] = { x: 0.815, xanchor: "left",
        y: domain[1], yanchor: "top", yref: "paper", font: { size: 11 },
        tracegroupgap: 2 };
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

  /* What links the curves and the 3D view: a time cursor one way, a click the other. */
  const link = { curves: null, cursorShape: -1, onPickTime: null, pending: null };

  function showCursor(t) {
    if (!link.curves) return;
    if (link.pending) cancelAnimationFrame(link.pending);
    link.pending = requestAnimationFrame(() => {
      link.pending = null;
      const i = link.cursorShape;
      Plotly.relayout(link.curves, { ["shapes[" + i + "].x0"]: t, ["shapes[" + i + "].x1"]: t,
        ["shapes[" + i + "].visible"]: true });
    });
  }

  /* The frame-index window [i0, i1) of a time range (null: the whole trial). */
  function window_(table, range) {
    const n = table.header.shape[1];
    if (!range) return [0, n];
    const t0 = table.data[0];
    const rate = table.header.rate_hz;
    const i0 = Math.max(0, Math.floor((range[0] - t0) * rate));
    const i1 = Math.min(n, Math.ceil((range[1] - t0) * rate) + 1);
    return [Math.min(i0, n - 1), Math.max(i1, i0 + 1)];
  }

  function drawnData(fig, table, range, div) {
    const buckets = Math.max(200, Math.ceil(div.clientWidth * 0.8));
    const [i0, i1] = window_(table, range);
    const time = fig.rows[0].built.time;
    const xs = [], ys = [];
    for (const trace of fig.traces) {
      const e = envelope(time, trace.full, i0, i1, buckets);
      xs.push(e.x);
      ys.push(e.y);
    }
    return { x: xs, y: ys, decimated: i1 - i0 > 2 * buckets };
  }

  function sayResolution(d, table) {
    const el = document.getElementById("curves-resolution");
    if (!el) return;
    el.textContent = d.decimated
      ? "on screen each curve is its min–max envelope (the lowest and highest value per " +
        "pixel column, so no peak is lost); zoom in to see single frames."
      : "each curve is drawn from every frame.";
  }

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
        div.dataset.decimated = String(d.decimated);
        sayResolution(d, table);
      });
    });
  }

  async function drawCurves() {
    const status = document.getElementById("curves-status");
    const div = document.getElementById("plot-curves");
    setStatus(status, "Loading angles…");
    let table;
    try {
      table = await UJI.fetchUjib(meta.anglesUrl);
    } catch (err) {
      setStatus(status, "The angles could not be loaded: " + err.message, true);
      return;
    }
    mark("anglesLoaded");
    setStatus(status, "");
    const fig = curvesFigure(table);
    const d = drawnData(fig, table, null, div);
    const traces = fig.traces.map((t, i) => {
      const { full, ...rest } = t;
      return { ...rest, x: d.x[i], y: d.y[i] };
    });
    await Plotly.newPlot(div, traces, fig.layout, CONFIG);
    // Plotly has drawn when newPlot resolves; the next frame is when it is on screen.
    await new Promise((resolve) => requestAnimationFrame(() => resolve()));
    mark("firstCurve");
    div.dataset.decimated = String(d.decimated);
    sayResolution(d, table);
    div.dataset.groups = JSON.stringify(
      Object.fromEntries(fig.rows.map((r) => [r.group.key, r.built.traces.length])));
    followZoom(div, fig, table);
    link.curves = div;
    link.cursorShape = fig.layout.shapes.length - 1;
    div.on("plotly_click", (ev) => {
      if (link.onPickTime && ev.points && ev.points.length) link.onPickTime(ev.points[0].x);
    });
    document.getElementById("curves").dataset.ready = "true";
  }

  /* ---- repetitions ------------------------------------------------------------------- */

  // Each repetition comes resampled by the server to 0..100 % of its duration.
  const REP_POINTS = 101;

  function meanSd(curves) {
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

  async function setUpRepetitions() {
    const section = document.getElementById("repetitions");
    if (!section) return;
    const select = document.getElementById("rep-angle");
    const div = document.getElementById("plot-repetitions");
    const status = document.getElementById("rep-status");
    const labels = new Map();
    for (const group of meta.groups) {
      for (const a of group.angles) labels.set(a.name, a);
    }
    setStatus(status, "Loading the repetitions…");
    let tables;
    try {
      tables = await Promise.all(meta.repetitions.map((r) => UJI.fetchUjib(r.normalisedUrl)));
    } catch (err) {
      setStatus(status, "The repetitions could not be loaded: " + err.message, true);
      return;
    }
    setStatus(status, "");
    const pct = Array.from({ length: REP_POINTS }, (_, i) => i);
    function draw() {
      const name = select.value;
      const angle = labels.get(name);
      const curves = [];
      const traces = [];
      meta.repetitions.forEach((rep, k) => {
        const c = angleRow(tables[k], name);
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
        margin: { l: 56, r: 12, t: 8, b: 40 }, height: 320,
        xaxis: { title: { text: "% of the trial's duration" }, range: [0, 100] },
        yaxis: { title: { text: angle.label + " (" + angle.unit + ")" } },
        legend: { x: 1.01, xanchor: "left", font: { size: 11 }, traceorder: "normal" },
      };
      Plotly.react(div, traces, layout, CONFIG).then(() => {
        div.dataset.traces = String(traces.length);
      });
    }
    select.addEventListener("change", draw);
    draw();
  }

  /* ---- 3D view ----------------------------------------------------------------------- */

  function finiteRange(data, offset, stride) {
    let lo = Infinity, hi = -Infinity;
    for (let i = offset; i < data.length; i += stride) {
      const v = data[i];
      if (v < lo) lo = v;
      if (v > hi) hi = v;
    }
    return lo <= hi ? [lo, hi] : [0, 1];
  }

  async function setUpView3d() {
    const section = document.getElementById("view3d");
    const div = document.getElementById("plot-3d");
    const slider = document.getElementById("frame-slider");
    const label = document.getElementById("frame-label");
    const play = document.getElementById("frame-play");
    const status = document.getElementById("view3d-status");
    const step = Math.max(1, Math.ceil(meta.nFrames / meta.maxFrames3d));
    setStatus(status, "Loading marker positions…");
    let m;
    try {
      m = await UJI.fetchUjib(meta.markersUrl + "?step=" + step);
    } catch (err) {
      setStatus(status, "The markers could not be loaded: " + err.message, true);
      return;
    }
    const h = m.header;
    const [nKept, nMarkers] = h.shape;
    setStatus(status, h.step > 1
      ? "Showing every " + h.step + "th frame (" + (h.rate_hz / h.step).toFixed(1) +
        " Hz) of this " + meta.nFrames + "-frame trial; the curves above use every frame."
      : "");
    const per = nMarkers * 3;
    const ranges = [0, 1, 2].map((c) => finiteRange(m.data, c, 3));
    const span = ranges.map((r) => Math.max(r[1] - r[0], 1));
    const biggest = Math.max(...span);

    function frameXYZ(k) {
      const base = k * per;
      const p = [[], [], []];
      for (let j = 0; j < nMarkers; j++) {
        for (let c = 0; c < 3; c++) p[c].push(m.data[base + j * 3 + c]);
      }
      const l = [[], [], []];
      for (const [a, b] of h.segments) {
        for (let c = 0; c < 3; c++) {
          l[c].push(m.data[base + a * 3 + c], m.data[base + b * 3 + c], NaN);
        }
      }
      return { p, l };
    }

    const first = frameXYZ(0);
    const traces = [
      { type: "scatter3d", mode: "lines", x: first.l[0], y: first.l[1], z: first.l[2],
        line: { width: 4, color: "#556" }, hoverinfo: "skip", name: "segments" },
      { type: "scatter3d", mode: "markers", x: first.p[0], y: first.p[1], z: first.p[2],
        text: h.names, hovertemplate: "%{text}<extra></extra>", name: "markers",
        marker: { size: 3.5, color: "#d62728" } },
    ];
    const axis = (i, t) => ({ title: { text: t + " (mm)" }, range: ranges[i] });
    const layout = {
      margin: { l: 0, r: 0, t: 0, b: 0 }, height: 460, showlegend: false,
      scene: { xaxis: axis(0, "X"), yaxis: axis(1, "Y"), zaxis: axis(2, "Z"),
        aspectmode: "manual",
        aspectratio: { x: span[0] / biggest, y: span[1] / biggest, z: span[2] / biggest },
        camera: { eye: { x: 0.9, y: 0.9, z: 0.7 } } },
      uirevision: "keep-camera",
    };
    await Plotly.newPlot(div, traces, layout, CONFIG);
    slider.max = String(nKept - 1);
    slider.disabled = false;
    play.disabled = false;
    div.dataset.frames = String(nKept);

    let pending = false;
    function show(k) {
      const t = (h.frames[k] - h.frames[0]) / h.rate_hz;
      label.textContent = "frame " + h.frames[k] + " · " + t.toFixed(2) + " s";
      showCursor(t);
      if (pending) return;
      pending = true;
      requestAnimationFrame(() => {
        pending = false;
        const f = frameXYZ(Number(slider.value));
        Plotly.restyle(div, { x: [f.l[0], f.p[0]], y: [f.l[1], f.p[1]], z: [f.l[2], f.p[2]] },
          [0, 1]);
      });
    }
    slider.addEventListener("input", () => show(Number(slider.value)));
    // A click on a curve shows that moment in 3D.
    link.onPickTime = (t) => {
      const k = Math.max(0, Math.min(nKept - 1, Math.round((t * h.rate_hz) / h.step)));
      slider.value = String(k);
      show(k);
    };
    show(0);

    let timer = null;
    play.addEventListener("click", () => {
      if (timer) {
        clearInterval(timer);
        timer = null;
        play.textContent = "Play";
        return;
      }
      play.textContent = "Pause";
      timer = setInterval(() => {
        slider.value = String((Number(slider.value) + 1) % nKept);
        show(Number(slider.value));
      }, (1000 * h.step) / h.rate_hz);
    });
  }

  /* Run fn once, when el first comes within a screen of the viewport. */
  function whenNear(el, fn) {
    if (!el) return;
    const io = new IntersectionObserver((entries) => {
      if (entries.some((e) => e.isIntersecting)) {
        io.disconnect();
        fn();
      }
    }, { rootMargin: "400px" });
    io.observe(el);
  }

  drawCurves().then(() => {
    whenNear(document.getElementById("repetitions"), setUpRepetitions);
    whenNear(document.getElementById("view3d"), setUpView3d);
  });
})();
