// The grid of every row: headline figures and histograms from /api/summary, then a
// virtually scrolled grid over /api/rows pages (only the cards in view exist in the DOM).
import { getJSON, fmt, el, orderParams, rowHref, statusOf } from './common.js';

const CARD_W = 192, CARD_H = 234, PAGE = 120, OVERSCAN = 2;
// What a card shows: the rest of each row stays on the server.
const FIELDS = 'image,status,converged,flagged,rmse_px,thumb';
const scroller = document.getElementById('scroller');
const spacer = document.getElementById('spacer');
const pages = new Map();      // page number -> Promise of rows
let total = 0, generation = 0, order = new URLSearchParams();
const shown = new Map();      // row position -> card element

function histogram(name, h) {
  const W = 180, H = 44;
  const fig = el('figure');
  if (!h) return fig;
  const max = Math.max(...h.counts, 1);
  const bw = W / h.counts.length;
  const svg = document.createElementNS('http://www.w3.org/2000/svg', 'svg');
  svg.setAttribute('width', W); svg.setAttribute('height', H);
  h.counts.forEach((c, i) => {
    const r = document.createElementNS('http://www.w3.org/2000/svg', 'rect');
    const bh = (c / max) * (H - 2);
    r.setAttribute('x', i * bw); r.setAttribute('width', Math.max(bw - 1, 1));
    r.setAttribute('y', H - bh); r.setAttribute('height', bh);
    const t = document.createElementNS('http://www.w3.org/2000/svg', 'title');
    t.textContent = `${c} rows`;
    r.append(t); svg.append(r);
  });
  fig.append(svg, el('figcaption', {}, `${name}: ${fmt(h.lo)} … ${fmt(h.hi)}`));
  return fig;
}

async function header() {
  const s = await getJSON('/api/summary');
  document.getElementById('run').textContent = s.run ? `run ${s.run}` : '';
  const figs = document.getElementById('figures');
  const fig = (v, label) => el('div', {}, el('b', {}, String(v)), el('span', {}, label));
  const p95 = s.summary && s.summary.rmse_px ? s.summary.rmse_px.p95 : null;
  figs.replaceChildren(
    fig(s.rows, 'rows'), fig(s.fitted, 'fitted'), fig(s.failed, 'failed'),
    fig(s.unconverged, 'unconverged'), fig(s.flagged, 'flagged'),
    fig(fmt(s.mean_rmse_px), 'mean RMSE (px)'), fig(fmt(p95), 'p95 RMSE (px)'));
  const hs = document.getElementById('histograms');
  const names = { rmse_px: 'RMSE (px)', pitch: 'pitch (°)', yaw: 'yaw (°)', roll: 'roll (°)', scale: 'scale' };
  hs.replaceChildren(...Object.entries(names).map(([k, n]) => histogram(n, s.histograms[k])));
  if (!s.has.uncertainty) disable('uncertainty', 'uncertainty (not in this run)');
  if (!s.has.lolo) disable('lolo', 'LOLO error (no evaluate --json here)');
}

function disable(value, label) {
  const o = document.querySelector(`#sort option[value="${value}"]`);
  o.disabled = true; o.textContent = label;
}

function readControls() {
  const p = new URLSearchParams();
  const sort = document.getElementById('sort').value;
  p.set('sort', (document.getElementById('desc').checked ? '-' : '') + sort);
  const f = [...document.querySelectorAll('input[name=filter]:checked')].map((i) => i.value);
  if (f.length) p.set('filter', f.join(','));
  const q = document.getElementById('search').value.trim();
  if (q) p.set('q', q);
  return p;
}

function writeControls(p) {
  const sort = p.get('sort') || 'rmse';
  document.getElementById('sort').value = sort.replace(/^-/, '');
  document.getElementById('desc').checked = sort.startsWith('-');
  const f = (p.get('filter') || '').split(',');
  for (const i of document.querySelectorAll('input[name=filter]')) i.checked = f.includes(i.value);
  document.getElementById('search').value = p.get('q') || '';
}

function page(n) {
  if (!pages.has(n)) {
    const g = generation;
    const qs = new URLSearchParams(order);
    qs.set('offset', n * PAGE); qs.set('limit', PAGE); qs.set('fields', FIELDS);
    pages.set(n, getJSON(`/api/rows?${qs}`).then((r) => {
      if (g === generation && r.total !== total) { total = r.total; layout(); }
      return r.rows;
    }));
  }
  return pages.get(n);
}

function card(row) {
  const thumb = el('div', { class: 'thumb' });
  if (row.thumb) thumb.append(el('img', { src: row.thumb, alt: row.image }));
  else thumb.append(row.status === 'ok' ? 'no overlay' : 'failed');
  const st = statusOf(row);
  return el('a', { class: 'card', href: rowHref(row.image, order), title: row.image },
    thumb, el('div', { class: 'name' }, row.image),
    el('div', { class: 'meta' }, el('span', {}, `RMSE ${fmt(row.rmse_px)}`),
      el('span', { class: `badge ${st}` }, st)));
}

function columns() { return Math.max(1, Math.floor((scroller.clientWidth - 16) / CARD_W)); }

function layout() {
  spacer.style.height = `${Math.ceil(total / columns()) * CARD_H + 16}px`;
  document.getElementById('count').textContent = `${total} rows`;
  draw();
}

function draw() {
  const cols = columns();
  const first = Math.max(0, Math.floor(scroller.scrollTop / CARD_H) - OVERSCAN);
  const last = Math.ceil((scroller.scrollTop + scroller.clientHeight) / CARD_H) + OVERSCAN;
  const lo = first * cols, hi = Math.min(total, last * cols);
  for (const [pos, e] of shown) if (pos < lo || pos >= hi) { e.remove(); shown.delete(pos); }
  const g = generation;
  for (let pos = lo; pos < hi; pos++) {
    if (shown.has(pos)) continue;
    shown.set(pos, null);
    page(Math.floor(pos / PAGE)).then((rows) => {
      const row = rows[pos % PAGE];
      if (g !== generation || !shown.has(pos) || shown.get(pos) || !row) return;
      const c = card(row);
      c.style.left = `${8 + (pos % cols) * CARD_W}px`;
      c.style.top = `${8 + Math.floor(pos / cols) * CARD_H}px`;
      spacer.append(c); shown.set(pos, c);
    }).catch(report);
  }
}

function report(err) {
  document.getElementById('count').textContent = String(err);
  throw err;
}

async function reload(push) {
  order = readControls();
  if (push) history.replaceState(null, '', `/?${order}`);
  generation++; pages.clear();
  for (const e of shown.values()) if (e) e.remove();
  shown.clear();
  const first = await page(0).catch(report);
  total = first === undefined ? 0 : total;
  scroller.scrollTop = 0;
  layout();
}

writeControls(orderParams(location.search));
for (const id of ['sort', 'desc']) document.getElementById(id).addEventListener('change', () => reload(true));
for (const i of document.querySelectorAll('input[name=filter]')) i.addEventListener('change', () => reload(true));
let typing;
document.getElementById('search').addEventListener('input', () => { clearTimeout(typing); typing = setTimeout(() => reload(true), 200); });
scroller.addEventListener('scroll', () => requestAnimationFrame(draw), { passive: true });
window.addEventListener('resize', layout);
header().catch(report);
reload(false).then(() => { document.body.dataset.ready = 'true'; });
