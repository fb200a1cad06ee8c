/* On every page: logging out first empties the Cache Storage where the trial pages keep
 * result data (static/js/ujib.js), so the next person at this browser finds none of it. */
"use strict";

(function () {
  const form = document.getElementById("logout-form");
  if (!form || !window.caches) return;
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    try {
      for (const name of await caches.keys()) {
        if (name.startsWith("uji-")) await caches.delete(name);
      }
    } finally {
      form.submit();
    }
  }, { once: true });
})();

/* The tokens page: a new token's field selects itself when focused, ready to copy. */
(function () {
  const field = document.getElementById("new-token-value");
  if (field) field.addEventListener("focus", () => field.select());
})();
