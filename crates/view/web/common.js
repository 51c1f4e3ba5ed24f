// Helpers shared by the two pages: fetching the API, formatting numbers, the order's query.

/** GET `url` as JSON; a non-2xx answer is an error naming the URL and the server's text. */
export async function getJSON(url) {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`${url}: ${r.status} ${await r.text()}`);
  return r.json();
}

/** A number with `d` decimals, or an en dash for null/NaN. */
export function fmt(x, d = 2) {
  return x === null || x === undefined || Number.isNaN(x) ? '–' : Number(x).toFixed(d);
}

/** Creates an element with attributes and children (strings become text). */
export function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v !== null && v !== undefined) e.setAttribute(k, v);
  }
  for (const c of children) e.append(c);
  return e;
}

/** The order (sort, filter, q) of a query string, as URLSearchParams. */
export function orderParams(search) {
  const p = new URLSearchParams(search);
  const out = new URLSearchParams();
  for (const k of ['sort', 'filter', 'q']) if (p.get(k)) out.set(k, p.get(k));
  return out;
}

/** The row page of an image key, keeping the order. */
export function rowHref(image, order) {
  const qs = order.toString();
  return `/row/${encodeURIComponent(image)}${qs ? '?' + qs : ''}`;
}

/** What a row's status badge says: failed, unconverged, flagged or ok. */
export function statusOf(row) {
  if (row.status !== 'ok') return 'failed';
  if (row.converged === false) return 'unconverged';
  if (row.flagged) return 'flagged';
  return 'ok';
}
