/* The trial page: angle curves by group, repetitions with mean and SD, a 3D marker view.
 *
 * The page carries a small JSON (#trial-meta): the angle dictionary's groups and labels,
 * the URLs of the binary data and the repetitions of the same task. The angle table comes
 * in one float32 response, at full resolution: one row per curve, handed to Plotly's WebGL
 * scatter as a typed-array view (no copy, no parsing). Groups are drawn one per animation
 * frame, so the first curve is on screen before the last group is built.
 * The marker positions for the 3D view are fetched only when the view comes into sight.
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

  const plots = [];
  let syncing = false;

  function linkTimeAxes(div) {
    div.on("plotly_relayout", (ev) => {
      if (syncing) return;
      let update = null;
      if ("xaxis.range[0]" in ev) {
        update = { "xaxis.range": [ev["xaxis.range[0]"], ev["xaxis.range[1]"]] };
      } else if (ev["xaxis.autorange"]) {
        update = { "xaxis.autorange": true };
      }
      if (!update) return;
      syncing = true;
      Promise.all(plots.filter((p) => p !== div).map((p) => Plotly.relayout(p, update)))
        .finally(() => { syncing = false; });
    });
  }

  function groupTraces(group, table) {
    const nFrames = table.header.shape[1];
    const time = table.data.subarray(0, nFrames);
    const rowOf = new Map(table.header.names.map((n, i) => [n, i + 1]));
    const joints = [...new Set(group.angles.map((a) => a.joint))];
    const traces = [];
    const runs = [];
    for (const angle of group.angles) {
      const row = rowOf.get(angle.name);
      if (row === undefined) continue;
      traces.push({
        type: "scattergl", mode: "lines", name: angle.label,
        x: time, y: table.data.subarray(row * nFrames, (row + 1) * nFrames),
        line: { width: 1.4, color: PALETTE[joints.indexOf(angle.joint) % PALETTE.length],
          dash: DASH[angle.kind] || "solid" },
        hovertemplate: "%{y:.1f} " + angle.unit + "<extra>" + angle.label + "</extra>",
      });
      if (table.header.filled[angle.name]) runs.push(table.header.filled[angle.name]);
    }
    return { traces, runs: mergeRuns(runs), time };
  }

  function drawGroup(group, table) {
    const div = document.getElementById("plot-" + group.key);
    const built = groupTraces(group, table);
    const section = div.closest("section");
    if (!built.traces.length) {
      section.hidden = true;
      return Promise.resolve(null);
    }
    const dt = 1 / table.header.rate_hz;
    const layout = {
      margin: { l: 56, r: 12, t: 8, b: 36 }, height: 260,
      xaxis: { title: { text: "time (s)" }, zeroline: false },
      yaxis: { title: { text: group.unit }, zeroline: true, zerolinecolor: "#ccc" },
      legend: { orientation: "v", x: 1.01, xanchor: "left", font: { size: 11 } },
      shapes: fillShapes(built.runs, built.time, dt),
      hovermode: "x unified",
    };
    const note = section.querySelector(".filled-note");
    if (note) {
      const n = built.runs.reduce((s, r) => s + r[1] - r[0], 0);
      note.textContent = n ? n + " frames use gap-filled markers (shaded)" : "";
    }
    return Plotly.newPlot(div, built.traces, layout, CONFIG).then(() => {
      div.dataset.traces = String(built.traces.length);
      plots.push(div);
      linkTimeAxes(div);
      return div;
    });
  }

  function nextFrame() {
    return new Promise((resolve) => requestAnimationFrame(() => resolve()));
  }

  async function drawCurves() {
    const status = document.getElementById("curves-status");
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
    let first = true;
    for (const group of meta.groups) {
      const div = await drawGroup(group, table);
      if (div && first) {
        first = false;
        mark("firstCurve");
      }
      await nextFrame();
    }
    mark("allCurves");
    document.getElementById("curves").dataset.ready = "true";
  }

  /* ---- repetitions ------------------------------------------------------------------- */

  const REP_POINTS = 101; // 0..100 % of the trial's duration

  /* Linear resampling of one curve onto REP_POINTS points; NaN stays NaN. */
  function resample(values) {
    const out = new Float32Array(REP_POINTS);
    const last = values.length - 1;
    for (let i = 0; i < REP_POINTS; i++) {
      const pos = (i / (REP_POINTS - 1)) * last;
      const lo = Math.floor(pos);
      const hi = Math.min(lo + 1, last);
      const w = pos - lo;
      out[i] = values[lo] * (1 - w) + values[hi] * w;
    }
    return out;
  }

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
    return table.data.subarray((i + 1) * n, (i + 2) * n);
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
      tables = await Promise.all(meta.repetitions.map((r) => UJI.fetchUjib(r.anglesUrl)));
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
        const row = angleRow(tables[k], name);
        if (!row) return;
        const c = resample(row);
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
        legend: { x: 1.01, xanchor: "left", font: { size: 11 } },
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
        aspectratio: { x: span[0] / biggest, y: span[1] / biggest, z: span[2] / biggest } },
      uirevision: "keep-camera",
    };
    await Plotly.newPlot(div, traces, layout, CONFIG);
    slider.max = String(nKept - 1);
    slider.disabled = false;
    play.disabled = false;
    div.dataset.frames = String(nKept);

    let pending = false;
    function show(k) {
      label.textContent = "frame " + h.frames[k] + " · " +
        ((h.frames[k] - h.frames[0]) / h.rate_hz).toFixed(2) + " s";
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
