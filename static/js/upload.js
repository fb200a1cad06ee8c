/* The upload form: rows of task files (a Django formset, one row per file) are added by
 * cloning the empty row the server rendered, and the new-subject fields show only when
 * "new subject" is chosen. Without JavaScript the form still works with the rows shown. */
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

  form.addEventListener("submit", () => {
    const button = form.querySelector("button[type=submit]");
    button.disabled = true;
    button.textContent = "Checking the files…";
  });
})();
