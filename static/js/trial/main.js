/* The trial page: angle curves by group (curves.js), the repetitions of the same task with
 * their mean and SD (repetitions.js), and a 3D marker view (view3d.js), all read from the
 * server's binary responses (ujib.js).
 *
 * The page carries a small JSON (#trial-meta): the angle dictionary's groups and labels,
 * the URLs of the binary data, the trial's events and the repetitions of the same task.
 * The curves come as min-max envelopes (series.js): a coarse level of the whole trial
 * first, whose download starts in the page head (prefetch.js), then the window shown at
 * the plot's resolution. Named events are drawn on the curves and edited there (events.js).
 * The repetitions and the marker positions for the 3D view are fetched when their section
 * comes near. */
import { mark, whenNear } from "./common.js";
import { drawCurves } from "./curves.js";
import { setUpEvents } from "./events.js";
import { setUpRepetitions } from "./repetitions.js";
import { setUpView3d } from "./view3d.js";

mark("modules"); // plotly.js has been evaluated (benchmarks/bench_trial_page.py)
const meta = JSON.parse(document.getElementById("trial-meta").textContent);

drawCurves(meta).then((curves) => {
  setUpEvents(meta, curves);
  whenNear(document.getElementById("repetitions"), () => setUpRepetitions(meta));
  whenNear(document.getElementById("view3d"), () => setUpView3d(meta, curves));
});
