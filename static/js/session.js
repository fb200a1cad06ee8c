/* The run's progress bar: polls the session's small JSON status while the worker runs, and
 * reloads the page once the run has ended, so that its results (or its error and the form
 * to re-run) are rendered by the server. */
"use strict";

(function () {
  const box = document.getElementById("run-progress");
  if (!box) return;
  const bar = box.querySelector("progress");
  const text = box.querySelector(".run-message");
  const url = box.dataset.statusUrl;
  const POLL_MS = 1000;

  function render(s) {
    box.dataset.status = s.status;
    if (typeof s.progress === "number") {
      bar.value = s.progress;
      bar.textContent = Math.round(s.progress * 100) + " %";
    }
    text.textContent = s.stage || s.status;
  }

  async function poll() {
    let s;
    try {
      const response = await fetch(url, { credentials: "same-origin",
        headers: { Accept: "application/json" } });
      if (!response.ok) throw new Error("status " + response.status);
      s = await response.json();
    } catch (err) {
      text.textContent = "Lost contact with the server (" + err.message + "); retrying…";
      setTimeout(poll, POLL_MS * 3);
      return;
    }
    render(s);
    if (s.finished) {
      window.location.reload();
    } else {
      setTimeout(poll, POLL_MS);
    }
  }

  if (box.dataset.finished !== "true") poll();
})();
