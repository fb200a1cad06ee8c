/* Loaded in the page's <head> as an async module with data-prefetch="URL": starts that
 * download at once, while the large plotting library is still loading; the page's modules
 * then find it through fetchUjib (ujib.js). */
import { fetchUjib } from "./ujib.js";

for (const script of document.querySelectorAll("script[data-prefetch]")) {
  fetchUjib(script.dataset.prefetch).catch(() => {});
}
