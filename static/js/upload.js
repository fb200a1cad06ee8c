/* The upload form: rows of task files (a Django formset, one row per file) are added by
 * cloning the empty row the server rendered, and the new-subject fields show only when
 * "new subject" is chosen; the script sends the form itself to show a progress bar. Without
 * JavaScript the form still works with the rows shown. */
"use strict";

(function () {
  const form = document.getElementById("upload-form");
  if (!form) return;

  const rows = document.getElementById("task-rows");
  const template = document.getElementById("task-row-template");
  const total = form.querySelector("input[name$='-TOTAL_FORMS']");
  document.getElementById("add-task").addEventListener("click", () => {
    const index = Number(total.value);
    const html = template.innerHTML.replace(/__prefix__/g, String(index));
    rows.insertAdjacentHTML("beforeend", html);
    total.value = String(index + 1);
    const added = rows.lastElementChild;
    const file = added.querySelector("input[type=file]");
    if (file) file.focus();
  });
  rows.addEventListener("click", (ev) => {
    const button = ev.target.closest(".remove-task");
    if (!button) return;
    const row = button.closest(".task-row");
    // Mark the row deleted (formset can_delete) rather than renumbering the formset.
    const del = row.querySelector("input[name$='-DELETE']");
    if (del) del.checked = true;
    row.hidden = true;
  });

  const choice = form.querySelector("select[name='subject']");
  const fresh = document.getElementById("new-subject");
  function toggle() {
    fresh.hidden = choice.value !== "";
  }
  if (choice && fresh) {
    choice.addEventListener("change", toggle);
    toggle();
  }

  // The form is sent with XMLHttpRequest only to show how far the upload is (a session can
  // be hundreds of MB); what the server answers is then shown as the browser would show it.
  const button = form.querySelector("button[type=submit]");
  const label = button.textContent;
  const bar = document.getElementById("upload-bar");
  const status = document.getElementById("upload-status");

  function amounts(sent, total) {
    const unit = total >= 1e6 ? 1e6 : 1e3;
    const digits = total / unit >= 10 ? 0 : 1;
    const n = (bytes) => (bytes / unit).toFixed(digits);
    return `${n(sent)} of ${n(total)} ${unit === 1e6 ? "MB" : "kB"}`;
  }

  function show(text, isError) {
    status.textContent = text;
    status.classList.toggle("error", Boolean(isError));
  }

  function failed(text) {
    bar.hidden = true;
    button.disabled = false;
    button.textContent = label;
    show(text, true);
  }

  form.addEventListener("submit", (ev) => {
    ev.preventDefault();
    if (button.disabled) return;
    button.disabled = true;
    button.textContent = "Uploading…";
    bar.value = 0;
    bar.hidden = false;
    show("Uploading…");

    const xhr = new XMLHttpRequest();
    // The answer's URL is compared with this one to tell a redirect; it has no fragment.
    const url = form.action.split("#")[0];
    let said = 0;
    let sent = false;
    xhr.upload.addEventListener("progress", (e) => {
      // The text is a live region: rewritten on every event, a screen reader would never
      // get to the end of it. The bar moves with the text so that the two agree.
      const now = Date.now();
      if (!e.lengthComputable || now - said < 1000) return;
      said = now;
      const percent = Math.floor((100 * e.loaded) / e.total);
      bar.value = percent;
      show(`Uploading ${amounts(e.loaded, e.total)}, ${percent} %`);
    });
    xhr.upload.addEventListener("load", () => {
      sent = true;
      bar.value = 100;
      button.textContent = "Checking the files…";
      show("Checking the files…");
    });
    xhr.addEventListener("load", () => {
      // The view answers a created session with 201 rather than a redirect: the request
      // would follow a redirect out of sight and use up the session page's message.
      if (xhr.status === 201 && xhr.getResponseHeader("Location")) {
        window.location.assign(xhr.getResponseHeader("Location"));
        return;
      }
      if (xhr.responseURL && xhr.responseURL !== url) {
        window.location.assign(xhr.responseURL);
        return;
      }
      const type = xhr.getResponseHeader("Content-Type") || "";
      if (type.startsWith("text/html")) {
        // The form with its problems marked, as the normal submission would have shown it.
        document.open();
        document.write(xhr.responseText);
        document.close();
        return;
      }
      failed(
        `The server did not take the upload (${xhr.status} ${xhr.statusText}). ` +
          "Your files are still chosen.",
      );
    });
    xhr.addEventListener("error", () => {
      // Once every byte was sent the server may have stored the session before the
      // connection broke; sending it again would store it twice.
      failed(
        sent
          ? "The connection to the server was lost after the files were sent. " +
              "The session may have been stored: look on the dashboard before sending it " +
              "again. Your files are still chosen."
          : "The upload failed: the connection to the server was lost. " +
              "Your files are still chosen: press the button to try again.",
      );
    });
    xhr.addEventListener("abort", () => {
      failed(
        "The upload was stopped before the server answered. " +
          "Your files are still chosen: press the button to try again.",
      );
    });
    xhr.open("POST", url);
    xhr.setRequestHeader("X-Requested-With", "XMLHttpRequest");
    xhr.send(new FormData(form));
  });
})();
