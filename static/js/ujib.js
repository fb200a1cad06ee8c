/* Reader of the pages' binary responses (see ujiweb/web/encoding.py for the layout):
 * uint32 header length, JSON header, padding to 4 bytes, float32 payload.
 * The payload is little-endian; Float32Array uses the machine's order, which is
 * little-endian on every browser platform in use, so the view is taken without a copy.
 *
 * A result's data never changes (a re-run makes a new result with new URLs), so responses
 * are kept in the browser's Cache Storage: a trial's table is tens of megabytes for a long
 * trial, more than the HTTP cache keeps per entry. The newest CACHE_ENTRIES are kept, and
 * logging out empties the cache (static/js/site.js).
 *
 * Loaded in the page's <head> with data-prefetch="URL", it starts that download at once,
 * while the large plotting library is still loading; UJI.fetchUjib(URL) then returns it. */
"use strict";

window.UJI = window.UJI || {};

UJI.CACHE = "uji-results-v1";
UJI.CACHE_ENTRIES = 12;

UJI.readUjib = function (buffer) {
  const n = new DataView(buffer).getUint32(0, true);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 4, n)));
  const start = 4 + n + ((4 - ((4 + n) % 4)) % 4);
  const count = header.shape.reduce((a, b) => a * b, 1);
  return { header: header, data: new Float32Array(buffer, start, count) };
};

function network(url) {
  return fetch(url, { credentials: "same-origin" });
}

async function trim(cache) {
  const keys = await cache.keys();
  for (const key of keys.slice(0, Math.max(0, keys.length - UJI.CACHE_ENTRIES))) {
    await cache.delete(key);
  }
}

/* The response from Cache Storage, else from the network (and stored on the way). */
async function cachedResponse(url) {
  if (!window.caches) return network(url); // not a secure context (plain http)
  let cache;
  try {
    cache = await caches.open(UJI.CACHE);
    const hit = await cache.match(url);
    if (hit) return hit;
  } catch (err) {
    return network(url);
  }
  const response = await network(url);
  if (response.ok) {
    cache.put(url, response.clone()).then(() => trim(cache)).catch(() => {});
  }
  return response;
}

const started = new Map();

UJI.fetchUjib = function (url) {
  if (!started.has(url)) {
    started.set(url, (async () => {
      const response = await cachedResponse(url);
      if (!response.ok) {
        throw new Error(url + ": the server answered " + response.status);
      }
      return UJI.readUjib(await response.arrayBuffer());
    })());
  }
  const pending = started.get(url);
  pending.catch(() => started.delete(url)); // a failed download may be tried again
  return pending;
};

if (document.currentScript && document.currentScript.dataset.prefetch) {
  UJI.fetchUjib(document.currentScript.dataset.prefetch).catch(() => {});
}
