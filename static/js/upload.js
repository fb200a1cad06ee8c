/* The upload form: rows of task files (a Django formset, one row per file) are added by
 * cloning the empty row the server rendered, and the new-subject fields show only when
 * "new subject" is chosen. The script sends the form itself to show a progress bar, and
 * shows the problems the server answers (JSON, as the API lists them) next to the inputs
 * they concern, with the chosen files kept. Without JavaScript the form still works with
 * the rows shown, and the server answers a refusal with the form and its problems marked. */

const form = document.getElementById("upload-form");
if (form) {
  setUpRows(form);
  setUpSubject(form);
  setUpSending(form);
}

function setUpRows(form) {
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
}

function setUpSubject(form) {
  const choice = form.querySelector("select[name='subject']");
  const fresh = document.getElementById("new-subject");
  if (!choice || !fresh) return;
  const toggle = () => {
    fresh.hidden = choice.value !== "";
  };
  choice.addEventListener("change", toggle);
  toggle();
}

function errorList(field, messages) {
  const ul = document.createElement("ul");
  ul.className = "errorlist";
  if (field) ul.dataset.field = field;
  for (const text of messages) {
    const li = document.createElement("li");
    li.textContent = text;
    ul.append(li);
  }
  return ul;
}

/* Remove the problems shown by an earlier answer (the server's or this script's). */
function clearProblems(form) {
  for (const el of form.querySelectorAll(".errorlist")) el.remove();
  for (const el of form.querySelectorAll(".has-errors")) el.classList.remove("has-errors");
  const box = document.getElementById("form-problems");
  box.querySelector(".errorlist-general").replaceChildren();
}

/* Each problem next to its input (`field` is the input's name), its task row (the row's
 * prefix) or, for the form as a whole, in the box above the form. */
function showProblems(form, problems) {
  clearProblems(form);
  const byField = new Map();
  for (const p of problems) {
    if (!byField.has(p.field)) byField.set(p.field, []);
    byField.get(p.field).push(p.message);
  }
  const general = [];
  for (const [field, messages] of byField) {
    const input = field && form.querySelector(`[name="${CSS.escape(field)}"]`);
    const row = field && form.querySelector(`[data-row="${CSS.escape(field)}"]`);
    const place = input ? input.closest(".field") : row;
    if (!place) {
      general.push(...messages);
      continue;
    }
    place.classList.add("has-errors");
    place.append(errorList(input ? field : "", messages));
    const taskRow = place.closest(".task-row");
    if (taskRow) taskRow.classList.add("has-errors");
  }
  const box = document.getElementById("form-problems");
  box.querySelector(".errorlist-general").replaceChildren(
    ...general.map((text) => Object.assign(document.createElement("li"), { textContent: text })),
  );
  box.querySelector(".lead-resubmit").hidden = true;
  box.querySelector(".lead-kept").hidden = false;
  box.hidden = false;
  box.scrollIntoView({ block: "start" });
}

function amounts(sent, total) {
  const unit = total >= 1e6 ? 1e6 : 1e3;
  const digits = total / unit >= 10 ? 0 : 1;
  const n = (bytes) => (bytes / unit).toFixed(digits);
  return `${n(sent)} of ${n(total)} ${unit === 1e6 ? "MB" : "kB"}`;
}

function setUpSending(form) {
  // The form is sent with XMLHttpRequest only to show how far the upload is (a session can
  // be hundreds of MB).
  const button = form.querySelector("button[type=submit]");
  const label = button.textContent;
  const bar = document.getElementById("upload-bar");
  const status = document.getElementById("upload-status");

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

  function refused(xhr) {
    let body = null;
    if ((xhr.getResponseHeader("Content-Type") || "").startsWith("application/json")) {
      try {
        body = JSON.parse(xhr.responseText);
      } catch (err) {
        body = null;
      }
    }
    if (!body || !Array.isArray(body.problems)) {
      failed(
        `The server did not take the upload (${xhr.status} ${xhr.statusText}). ` +
          "Your files are still chosen.",
      );
      return;
    }
    showProblems(form, body.problems);
    // Refusals of the quality checks only: offer "Store anyway" (with a reason).
    const anyway = document.getElementById("store-anyway");
    if (anyway) anyway.hidden = !body.overridable;
    failed(
      "Nothing was stored or queued: " + body.detail +
        " Your files are still chosen: fix what is marked and press the button again.",
    );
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
      refused(xhr);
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
    xhr.setRequestHeader("Accept", "application/json");
    xhr.send(new FormData(form));
  });
}
