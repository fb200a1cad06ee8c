/* The angle curves: every group of the angle dictionary is a row of its own figure
 * (curve_rows.js), one under the other, with its title, its units axis and its legend on the
 * right; the rows share the time axis. The curves are SVG lines, so the page needs no WebGL
 * context for them: browsers keep only a few alive, and the 3D view needs one.
 *
 * Plotly draws a figure in one go on the page's main thread: with every group in one figure
 * nothing was on screen until all the curves, legends and axes were drawn. So the first row
 * is drawn first, and the others one after the other, each in a task of its own after the
 * previous one is on screen, which leaves the page free to answer the reader between them.
 * Their sections (titles and heights) are laid out at once, so nothing moves while they are
 * drawn. The rows stay one figure to the reader: a zoom or pan of any row is applied to the
 * others when it ends (each follows, none answers back: a row told the window shown already
 * leaves it as it is), the window shown is loaded once for all rows, a click on any curve
 * picks a time, and the 3D view's frame and the named events are lines across every row. A
 * row drawn late is drawn as the others are now: the same samples, window, cursor and
 * events.
 *
 * A plot a thousand pixels wide cannot show 60,000 samples, and loading them all before the
 * first curve is slow: each curve is drawn from its min-max envelope (series.js), which
 * keeps every peak and trough. The first draw uses a coarse level of the whole trial; then,
 * and after every zoom or pan, the window shown is loaded again at the level the plot's
 * width needs, down to single frames. */
import { CONFIG, Plotly, fixHeight, mark, setStatus } from "./common.js";
import { buildRows, cursorIndex, plotShare, rowHeight, rowLayout, rowShapes, rowTraces,
  sameRange, shareLayout, xRangeOf } from "./curve_rows.js";
import { chooseBucket, fetchFirst, fetchWindow, frameWindow, seriesOf } from "./series.js";

// A double click shows the whole trial: Plotly's default goes back to the range a figure was
// drawn with first, and a row drawn while the others showed a window was drawn with it. The
// toolbar's "reset axes" goes back to that range too, so it is left out ("autoscale" stays).
const ROW_CONFIG = { ...CONFIG, doubleClick: "autosize",
  modeBarButtonsToRemove: [...CONFIG.modeBarButtonsToRemove, "resetScale2d"] };

/* Resolves at the next frame, when what was drawn is on screen. */
function nextFrame() {
  return new Promise((resolve) => requestAnimationFrame(() => resolve()));
}

/* Resolves once the page has been painted: after the next frame's rendering. */
function afterPaint() {
  return new Promise((resolve) => requestAnimationFrame(() => setTimeout(resolve, 0)));
}

/* The section of one row: its title (with the count of gap-filled frames) and its plot. */
function rowSection(row, last) {
  const section = document.createElement("div");
  section.className = "plot-section curve-row";
  section.dataset.group = row.group.key;
  const title = document.createElement("h3");
  title.textContent = row.group.title;
  if (row.filled) {
    const note = document.createElement("span");
    note.className = "filled-note";
    note.textContent = row.filled + " frames use gap-filled markers (shaded)";
    title.append(note);
  }
  const plot = document.createElement("div");
  plot.className = "plot curve-plot";
  fixHeight(plot, rowHeight(last));
  section.append(title, plot);
  return { section, plot };
}

/* The rows of the curves in `box` (#plot-curves), drawn and kept together; what the curves
 * offer the other sections: a time cursor, the times clicked and the events drawn. */
class Curves {
  constructor(box, meta, header, status) {
    this.box = box;
    this.meta = meta;
    this.status = status;
    this.rate = header.rate_hz;
    this.rows = buildRows(meta.groups, header);
    // What every row shows, drawn or not yet: samples (angle name -> {x, y}) and their
    // level and window, the time range (null: the whole trial), the legends' share of the
    // width, the cursor (s, or null) and the events (name -> s).
    this.view = { series: null, level: null, range: null, share: plotShare(box.clientWidth),
      cursor: null, events: {} };
    this.plots = [];
    this.drawn = [];
    this.listeners = [];
    this.pendingCursor = null;
    this.asked = 0;
    this.shown = null;
    const sections = this.rows.map((row, i) => {
      const { section, plot } = rowSection(row, i === this.rows.length - 1);
      this.plots.push(plot);
      return section;
    });
    box.replaceChildren(...sections);
    box.dataset.groups = JSON.stringify(
      Object.fromEntries(this.rows.map((r) => [r.group.key, r.traces.length])));
  }

  /* Samples from one response of the envelope, for the rows drawn from now on. */
  take(table) {
    const h = table.header;
    this.view.series = seriesOf(table);
    this.view.level = { bucket: h.bucket, start: h.start, stop: h.stop };
  }

  /* Draw row i as the others are now. */
  async draw(i) {
    const row = this.rows[i];
    const plot = this.plots[i];
    const layout = rowLayout(row, i === this.rows.length - 1, this.rate, this.view);
    const drawing = Plotly.newPlot(plot, rowTraces(row, this.view.series), layout,
      ROW_CONFIG);
    // From now on every change of the view reaches this row too (Plotly queues a change
    // made while a figure is being drawn after the drawing).
    this.drawn.push(i);
    plot.on("plotly_relayout", (ev) => this.follow(i, ev));
    plot.on("plotly_click", (ev) => {
      if (!ev.points || !ev.points.length) return;
      for (const fn of this.listeners) fn(ev.points[0].x);
    });
    await drawing;
  }

  /* Draw every row after the first, one per task, each after the previous is on screen. */
  async drawRest() {
    for (let i = 1; i < this.rows.length; i++) {
      await afterPaint();
      await this.draw(i);
    }
  }

  /* A row's plotly_relayout: if it moved the time window (a zoom, a pan, a double click),
   * move the others to it and load it. The others' own events then carry the window shown
   * already, and stop there. */
  follow(i, ev) {
    const range = xRangeOf(ev);
    if (range === undefined || sameRange(range, this.view.range)) return;
    this.view.range = range;
    // Back to the whole trial, every axis is autoscaled, as the double-clicked row's are.
    const update = range ? { "xaxis.range": range.slice() }
      : { "xaxis.autorange": true, "yaxis.autorange": true };
    for (const j of this.drawn) {
      if (j !== i) Plotly.relayout(this.plots[j], update);
    }
    this.show(range);
  }

  /* Load and draw the window `range` (s; null: the whole trial) at the level the plots'
   * width needs; a response that a newer request overtook is dropped. */
  async show(range) {
    const [i0, i1] = frameWindow(this.meta.nFrames, this.rate, range);
    const px = Math.max(200, Math.ceil(this.box.clientWidth * this.view.share));
    const bucket = chooseBucket(this.meta.buckets, i1 - i0, px);
    const key = bucket + ":" + i0 + ":" + i1;
    // Counted first: a response still on its way for an earlier window is then dropped,
    // also when this window is the one shown and needs no request.
    const ticket = ++this.asked;
    if (key === this.shown) return;
    let table;
    try {
      table = await fetchWindow(this.meta, bucket, i0, i1);
    } catch (err) {
      setStatus(this.status, "These frames could not be loaded: " + err.message, true);
      return;
    }
    if (ticket !== this.asked) return;
    setStatus(this.status, "");
    this.take(table);
    const series = this.view.series;
    await Promise.all(this.drawn.map((j) => {
      const names = this.rows[j].names;
      return Plotly.restyle(this.plots[j], { x: names.map((n) => series.get(n).x),
        y: names.map((n) => series.get(n).y) });
    }));
    this.shown = key;
    this.sayResolution();
  }

  /* The level drawn, in the box's data attributes and in words under the section's title. */
  sayResolution() {
    const d = this.view.level;
    this.box.dataset.bucket = String(d.bucket);
    this.box.dataset.window = d.start + "-" + d.stop;
    this.box.dataset.decimated = String(d.bucket > 1);
    const el = document.getElementById("curves-resolution");
    if (!el) return;
    el.textContent = d.bucket > 1
      ? "on screen each curve is its min–max envelope (the lowest and highest value of every " +
        d.bucket + " frames, so no peak is lost); zoom in to see single frames."
      : "each curve is drawn from every frame.";
  }

  /* Move the legends when the box crosses the narrow width, either way. */
  followWidth() {
    new ResizeObserver(() => {
      const share = plotShare(this.box.clientWidth);
      if (share === this.view.share) return;
      this.view.share = share;
      for (const j of this.drawn) Plotly.relayout(this.plots[j], shareLayout(share));
    }).observe(this.box);
  }

  /* Show the vertical line at time t (s) in every row. */
  showCursor(t) {
    this.view.cursor = t;
    if (this.pendingCursor) cancelAnimationFrame(this.pendingCursor);
    this.pendingCursor = requestAnimationFrame(() => {
      this.pendingCursor = null;
      for (const j of this.drawn) {
        const s = "shapes[" + cursorIndex(this.rows[j]) + "]";
        Plotly.relayout(this.plots[j], { [s + ".x0"]: this.view.cursor,
          [s + ".x1"]: this.view.cursor, [s + ".visible"]: true });
      }
    });
  }

  /* Call fn(t) with the time of every click on a curve, in any row. */
  onPick(fn) {
    this.listeners.push(fn);
  }

  /* Draw `events` (name -> time in s) as labelled dashed lines across every row. */
  showEvents(events) {
    this.view.events = { ...events };
    return Promise.all(this.drawn.map((j) => Plotly.relayout(this.plots[j],
      { shapes: rowShapes(this.rows[j], this.rate, this.view.cursor, this.view.events) })));
  }
}

/* Load the whole trial's coarse level and draw its first row, then the others, and follow
 * the zoom; the curves (for the cursor and the events), or null if they could not be
 * loaded. */
export async function drawCurves(meta) {
  const status = document.getElementById("curves-status");
  const box = document.getElementById("plot-curves");
  const section = document.getElementById("curves");
  setStatus(status, "Loading angles…");
  let table;
  try {
    table = await fetchFirst(meta);
  } catch (err) {
    setStatus(status, "The angles could not be loaded: " + err.message, true);
    return null;
  }
  mark("anglesLoaded");
  setStatus(status, "");
  const curves = new Curves(box, meta, table.header, status);
  curves.take(table);
  curves.shown = meta.firstBucket + ":0:" + meta.nFrames;
  await curves.draw(0);
  // Plotly has drawn when newPlot resolves; the next frame is when it is on screen.
  await nextFrame();
  mark("firstCurve");
  curves.sayResolution();
  curves.followWidth();
  section.dataset.ready = "true";
  // The level the plots' width needs is loaded while the other rows are drawn; a row drawn
  // after it came is drawn from it.
  const sharp = curves.show(null);
  curves.drawRest().then(async () => {
    await nextFrame();
    mark("allCurves");
    section.dataset.allDrawn = "true";
    await sharp;
    section.dataset.sharp = "true";
  });
  return curves;
}
