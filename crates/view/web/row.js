// One row: overlay (with the landmarks marked), the fitted mesh in 3D (three.js, orbit
// controls), camera, each landmark's fitted and given position and residual, files, and the previous and next rows of the order it was opened from.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { PLYLoader } from 'three/addons/loaders/PLYLoader.js';
import { OBJLoader } from 'three/addons/loaders/OBJLoader.js';
import { getJSON, fmt, el, orderParams, rowHref, statusOf } from './common.js';

const image = decodeURIComponent(location.pathname.slice('/row/'.length));
const order = orderParams(location.search);

function nav(id, target) {
  const a = document.getElementById(id);
  if (target) a.href = rowHref(target, order);
  else a.setAttribute('aria-disabled', 'true');
}

function cameraTable(row) {
  const t = document.getElementById('camera');
  const rows = [
    ['scale (px per model unit)', fmt(row.scale, 4)], ['pitch (°)', fmt(row.pitch)],
    ['yaw (°)', fmt(row.yaw)], ['roll (°)', fmt(row.roll)],
    ['translation (px)', `${fmt(row.tx, 1)}, ${fmt(row.ty, 1)}`],
    ['landmark RMSE (px)', fmt(row.rmse_px, 3)], ['objective', fmt(row.objective, 4)],
    ['iterations', row.iterations ?? '–'], ['converged', String(row.converged ?? '–')],
    ['image height', row.image_height ?? '–'],
  ];
  if (row.sd_yaw !== undefined) {
    rows.push(['sd scale', fmt(row.sd_scale, 4)],
      ['sd pitch / yaw / roll (°)', `${fmt(row.sd_pitch)} / ${fmt(row.sd_yaw)} / ${fmt(row.sd_roll)}`]);
  }
  if (row.lolo !== null) rows.push(['LOLO error (mean)', fmt(row.lolo, 3)]);
  if (row.status !== 'ok') rows.push(['reason', row.reason ?? '']);
  t.replaceChildren(...rows.map(([k, v]) => el('tr', {}, el('th', {}, k), el('td', { class: 'n' }, String(v)))));
}

// Each landmark: fitted and given position and the residual between them (pixels, y down).
function landmarkTable(points, residual) {
  const t = document.getElementById('landmarks');
  if (!points.length) { t.replaceChildren(el('tr', {}, el('td', {}, 'no fitted_landmarks.csv in this run'))); return; }
  const n = (x, d = 1) => el('td', { class: 'n' }, fmt(x, d));
  const head = el('tr', {}, ...['landmark', 'fitted x', 'fitted y', 'given x', 'given y', 'residual (px)'].map((h) => el('th', {}, h)));
  const rows = points.map((p) => el('tr', {}, el('td', {}, p.name), n(p.x), n(p.y), n(p.given_x), n(p.given_y), n(p.residual_px, 2)));
  const foot = residual.rmse_px === null
    ? el('tr', {}, el('td', { colspan: 6, class: 'note' }, residual.given_missing ? `given positions: ${residual.given_missing}` : 'no landmark has both positions'))
    : el('tr', { class: 'total' }, el('th', { colspan: 5 }, `RMSE over ${residual.landmarks} landmarks`), n(residual.rmse_px, 3));
  t.replaceChildren(head, ...rows, foot);
}

// Given (blue ring) and fitted (red dot) landmarks over the overlay, joined by the residual:
// overlays are drawn in the photo's pixels, so the SVG's viewBox is the picture's size.
function landmarkMarks(img, points) {
  const ns = 'http://www.w3.org/2000/svg';
  const svg = document.createElementNS(ns, 'svg');
  svg.setAttribute('class', 'marks');
  svg.setAttribute('viewBox', `0 0 ${img.naturalWidth} ${img.naturalHeight}`);
  const r = Math.max(img.naturalWidth, img.naturalHeight) / 160;
  const add = (tag, attrs, parent) => {
    const e = document.createElementNS(ns, tag);
    for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
    parent.append(e); return e;
  };
  for (const p of points) {
    if (p.x === null || p.y === null) continue;
    const g = add('g', {}, svg);
    add('title', {}, g).textContent = `${p.name}: residual ${fmt(p.residual_px)} px`;
    if (p.given_x !== null) {
      add('line', { x1: p.given_x, y1: p.given_y, x2: p.x, y2: p.y, class: 'res' }, g);
      add('circle', { cx: p.given_x, cy: p.given_y, r: r * 1.6, class: 'given' }, g);
    }
    add('circle', { cx: p.x, cy: p.y, r, class: 'fitted' }, g);
  }
  img.after(svg);
}

function loadMesh(url) {
  const ext = url.split('?')[0].split('.').pop().toLowerCase();
  return new Promise((resolve, reject) => {
    if (ext === 'glb' || ext === 'gltf') {
      new GLTFLoader().load(url, (g) => resolve(g.scene), undefined, reject);
    } else if (ext === 'ply') {
      new PLYLoader().load(url, (geo) => {
        geo.computeVertexNormals();
        const colours = geo.hasAttribute('color');
        resolve(new THREE.Mesh(geo, new THREE.MeshStandardMaterial({ color: colours ? 0xffffff : 0xd9c2a6, vertexColors: colours, roughness: 0.8 })));
      }, undefined, reject);
    } else {
      new OBJLoader().load(url, resolve, undefined, reject);
    }
  });
}

async function show3d(row) {
  const box = document.getElementById('view3d');
  const note = document.getElementById('meshnote');
  if (!row.mesh) {
    note.textContent = row.status === 'ok'
      ? 'This run has no meshes, and the model its summary.json names is not at hand to make them: fit with --outputs …,meshes-glb to see the fit in 3D.'
      : 'The fit failed: no mesh.';
    box.remove();
    document.body.dataset.mesh = 'none';
    return;
  }
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio);
  renderer.setSize(box.clientWidth, box.clientHeight);
  box.append(renderer.domElement);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xe9e9e4);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(1, 1, 2);
  scene.add(sun);
  const object = await loadMesh(row.mesh);
  object.traverse((o) => {
    if (!o.isMesh) return;
    const m = o.material;
    // A GLB without a material gets three's default grey; give it a skin tone unless it
    // carries vertex colours (the uncertainty output) or a texture.
    if (m && !m.map && !o.geometry.hasAttribute('color') && m.name === '') m.color = new THREE.Color(0xd9c2a6);
    if (o.geometry.hasAttribute('color')) m.vertexColors = true;
    m.side = THREE.DoubleSide;
    if (!o.geometry.hasAttribute('normal')) o.geometry.computeVertexNormals();
  });
  scene.add(object);
  const bounds = new THREE.Box3().setFromObject(object);
  const centre = bounds.getCenter(new THREE.Vector3());
  const radius = bounds.getSize(new THREE.Vector3()).length() / 2 || 1;
  const camera = new THREE.PerspectiveCamera(35, box.clientWidth / box.clientHeight, radius / 100, radius * 100);
  camera.position.copy(centre).add(new THREE.Vector3(0, 0, radius * 3.2));
  const controls = new OrbitControls(camera, renderer.domElement);
  controls.target.copy(centre);
  controls.update();
  const render = () => renderer.render(scene, camera);
  controls.addEventListener('change', render);
  window.addEventListener('resize', () => {
    camera.aspect = box.clientWidth / box.clientHeight;
    camera.updateProjectionMatrix();
    renderer.setSize(box.clientWidth, box.clientHeight);
    render();
  });
  render();
  const colours = [];
  if (row.texture) colours.push('textured');
  object.traverse((o) => { if (o.isMesh && o.geometry.hasAttribute('color')) colours.push('coloured by posterior sd: white surest, red least sure'); });
  if (row.mesh.startsWith('/mesh/')) colours.push("made by the viewer from params.csv's α and the run's model (the run wrote no meshes)");
  const meshName = row.mesh.startsWith('/mesh/') ? `the mesh of ${row.image}` : row.mesh.split('/').pop();
  note.textContent = `${meshName}${colours.length ? ' · ' + [...new Set(colours)].join(' · ') : ''}`;
  document.body.dataset.mesh = 'drawn';
}

async function main() {
  const qs = new URLSearchParams(order);
  qs.set('image', image);
  const r = await getJSON(`/api/row?${qs}`);
  const row = r.row;
  document.title = `${row.image} · cafm view`;
  document.getElementById('title').textContent = row.image;
  const st = statusOf(row);
  const badge = document.getElementById('status');
  badge.textContent = st; badge.className = `badge ${st}`;
  document.getElementById('back').href = `/${order.toString() ? '?' + order : ''}`;
  document.getElementById('position').textContent = r.position === null ? 'not in this order' : `${r.position + 1} of ${r.total}`;
  nav('prev', r.prev); nav('next', r.next);
  const ov = document.getElementById('overlay');
  if (row.overlay) {
    const img = el('img', { src: row.overlay, alt: `overlay of ${row.image}` });
    const frame = el('div', { class: 'frame' }, img);
    ov.append(frame);
    const mark = () => { if (r.landmarks.length) landmarkMarks(img, r.landmarks); };
    if (img.complete && img.naturalWidth) mark(); else img.addEventListener('load', mark, { once: true });
  }
  else ov.append(el('p', { class: 'note' }, 'No overlay in this run (fit with --outputs …,overlays).'));
  cameraTable(row);
  landmarkTable(r.landmarks, r.residual);
  document.getElementById('files').replaceChildren(
    ...r.files.map((f) => el('li', {}, el('a', { href: f.url }, f.name), ` (${f.what})`)));
  await show3d(row);
  document.body.dataset.ready = 'true';
}

main().catch((e) => {
  document.getElementById('meshnote').textContent = String(e);
  document.body.dataset.ready = 'error';
  throw e;
});
