/* Reader of the pages' binary responses (see ujiweb/web/encoding.py for the layout):
 * uint32 header length, JSON header, padding to 4 bytes, float32 payload.
 * The payload is little-endian; Float32Array uses the machine's order, which is
 * little-endian on every browser platform in use, so the view is taken without a copy. */
"use strict";

window.UJI = window.UJI || {};

UJI.readUjib = function (buffer) {
  const n = new DataView(buffer).getUint32(0, true);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 4, n)));
  const start = 4 + n + ((4 - ((4 + n) % 4)) % 4);
  const count = header.shape.reduce((a, b) => a * b, 1);
  return { header: header, data: new Float32Array(buffer, start, count) };
};

UJI.fetchUjib = async function (url) {
  const response = await fetch(url, { credentials: "same-origin" });
  if (!response.ok) {
    throw new Error(url + ": the server answered " + response.status);
  }
  return UJI.readUjib(await response.arrayBuffer());
};
