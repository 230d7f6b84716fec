// hvs web view: the verified world, live (see server/web/API.md for the HTTP API this page reads).
//
// Scene graph (three.js is y-up, looking down -z):
//   scene
//   ├─ frameRoot   rotation.x = π: the OpenCV camera frame of the latest verified frame (x right, y down, z forward)
//   │   ├─ frame points (points.bin, camera frame), the frustum (fx, fy, cx, cy, width, height)
//   │   └─ one clone of the class's model per hypothesis, at T_cam_model, coloured by verdict
//   ├─ scanPlace   placed beside the frame's content (frame and scan have no common frame in the API)
//   │   ├─ grid (the world's z = 0 plane)
//   │   └─ worldGroup  rotation.x = -π/2: the z-up world frame of the latest scan
//   │       └─ the known world (world_url), scan points (new-object points orange), sensor pose, cluster boxes
//   └─ fileRoot    a .glb opened with "Open .glb" (its root node "hvs_camera_frame" does its own change of axes)
//
// Markers on #hvs-viewer once the state is shown: data-ready="1", data-version, data-objects (accepted objects
// shown), data-highlighted (new-object points shown); data-ready="0" while loading, data-error on a failed load.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';

const COLORS = {
  background: 0x15181c,
  accepted: 0x2ecc40,
  rejected: 0xe0342b,
  highlight: 0xff8c00,
  world: 0x9aa3ad,
  frustum: 0xf0d040,
  select: 0xffffff,
};
const FLOATS_PER_POINT = 7;

// index.html inserts this module from a script in <head>: wait for the body
if (document.readyState === 'loading') await new Promise((r) => document.addEventListener('DOMContentLoaded', r, { once: true }));

const root = document.getElementById('hvs-viewer');
const $ = (id) => document.getElementById(id);
const TOKEN = new URLSearchParams(location.search).get('token');

/** The URL with the page's token appended (every request of the page carries it). */
export function withToken(url) {
  const u = new URL(url, location.href);
  if (TOKEN) u.searchParams.set('token', TOKEN);
  return u.origin === location.origin ? u.pathname + u.search + u.hash : u.href;
}

// ---------------------------------------------------------------------------------------------------------------
// errors: console.error (tests fail on it) and the panel, only for real failures

const currentErrors = [];
function reportError(message) {
  const msg = `hvs viewer: ${message}`;
  console.error(msg);
  currentErrors.push(msg);
  const box = $('hvs-errors');
  box.hidden = false;
  box.textContent = currentErrors.slice(-8).join('\n');
  root.dataset.error = currentErrors[currentErrors.length - 1];
}
function clearErrors() {
  currentErrors.length = 0;
  $('hvs-errors').hidden = true;
  $('hvs-errors').textContent = '';
  delete root.dataset.error;
}
const errorText = (e) => (e && e.message ? e.message : String(e));

async function fetchChecked(path, what) {
  let res;
  try {
    res = await fetch(withToken(path), { cache: 'no-store' });
  } catch (e) {
    throw new Error(`${what}: cannot fetch ${path}: ${errorText(e)}`);
  }
  if (!res.ok) {
    let detail = '';
    try {
      const body = await res.text();
      try { detail = JSON.parse(body).error ?? body; } catch { detail = body; }
    } catch { /* no body */ }
    throw new Error(`${what}: ${path} answered HTTP ${res.status}${detail ? `: ${String(detail).slice(0, 200)}` : ''}`);
  }
  return res;
}

// ---------------------------------------------------------------------------------------------------------------
// renderer, camera, controls

const canvasBox = $('hvs-canvas-box');
let renderer;
try {
  // preserveDrawingBuffer: the browser test reads the canvas back to check it is not blank
  renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
} catch (e) {
  reportError(`WebGL is not available: ${errorText(e)}`);
  throw e;
}
renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
renderer.setClearColor(COLORS.background, 1);
canvasBox.insertBefore(renderer.domElement, canvasBox.firstChild);

const scene = new THREE.Scene();
const camera = new THREE.PerspectiveCamera(50, 1, 0.01, 200);
camera.position.set(0.6, 0.5, 1.0);
scene.add(camera);
scene.add(new THREE.HemisphereLight(0xffffff, 0x404855, 1.6));
const headLight = new THREE.DirectionalLight(0xffffff, 1.8);
headLight.position.set(0.3, 0.6, 0.2);
camera.add(headLight); // lights what the operator looks at
const controls = new OrbitControls(camera, renderer.domElement);
controls.enableDamping = false; // render on demand
controls.screenSpacePanning = true;

let renderQueued = false;
function renderNow() {
  renderQueued = false;
  renderer.render(scene, camera);
}
function requestRender() {
  if (renderQueued) return;
  renderQueued = true;
  requestAnimationFrame(renderNow);
}
controls.addEventListener('change', requestRender);
let userMoved = false;
controls.addEventListener('start', () => { userMoved = true; });

function resize() {
  const w = Math.max(1, canvasBox.clientWidth), h = Math.max(1, canvasBox.clientHeight);
  renderer.setSize(w, h, false);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
  renderNow();
}
new ResizeObserver(resize).observe(canvasBox);

// ---------------------------------------------------------------------------------------------------------------
// shared materials (never disposed)

const MAT = {
  // polygonOffset: a model wins the depth test against the observed points lying on its own surface
  accepted: new THREE.MeshStandardMaterial({ color: COLORS.accepted, roughness: 0.55, metalness: 0.0, side: THREE.DoubleSide,
    polygonOffset: true, polygonOffsetFactor: -2, polygonOffsetUnits: -8 }),
  rejected: new THREE.MeshStandardMaterial({ color: COLORS.rejected, roughness: 0.7, metalness: 0.0, transparent: true,
    opacity: 0.3, depthWrite: false, side: THREE.DoubleSide, polygonOffset: true, polygonOffsetFactor: -2,
    polygonOffsetUnits: -8 }),
  acceptedPoints: new THREE.PointsMaterial({ color: COLORS.accepted, size: 3, sizeAttenuation: false }),
  rejectedPoints: new THREE.PointsMaterial({ color: COLORS.rejected, size: 2, sizeAttenuation: false, transparent: true,
    opacity: 0.4, depthWrite: false }),
  acceptedLines: new THREE.LineBasicMaterial({ color: COLORS.accepted }),
  rejectedLines: new THREE.LineBasicMaterial({ color: COLORS.rejected, transparent: true, opacity: 0.4 }),
  world: new THREE.MeshStandardMaterial({ color: COLORS.world, roughness: 0.9, metalness: 0.0, transparent: true,
    opacity: 0.22, depthWrite: false, side: THREE.DoubleSide }),
  worldEdges: new THREE.LineBasicMaterial({ color: COLORS.world, transparent: true, opacity: 0.35 }),
  worldPoints: new THREE.PointsMaterial({ color: COLORS.world, size: 1.5, sizeAttenuation: false, transparent: true, opacity: 0.5 }),
  frustum: new THREE.LineBasicMaterial({ color: COLORS.frustum }),
  clusters: new THREE.LineBasicMaterial({ color: COLORS.highlight }),
  pointsColoured: new THREE.PointsMaterial({ size: 2, sizeAttenuation: false, vertexColors: true }),
  pointsHighlighted: new THREE.PointsMaterial({ color: COLORS.highlight, size: 5, sizeAttenuation: false }),
};

/** Gives every drawable of a model instance the verdict's material (the model's own colours are not used). */
function paintVerdict(obj, accepted) {
  obj.traverse((o) => {
    if (o.isMesh) o.material = accepted ? MAT.accepted : MAT.rejected;
    else if (o.isPoints) o.material = accepted ? MAT.acceptedPoints : MAT.rejectedPoints;
    else if (o.isLine) o.material = accepted ? MAT.acceptedLines : MAT.rejectedLines;
    o.renderOrder = accepted ? 0 : 2;
  });
}

// ---------------------------------------------------------------------------------------------------------------
// groups

const frameRoot = new THREE.Group();
frameRoot.name = 'frame (OpenCV camera frame)';
frameRoot.rotation.x = Math.PI;
const objectsGroup = new THREE.Group();
frameRoot.add(objectsGroup);
scene.add(frameRoot);

const scanPlace = new THREE.Group();
scanPlace.name = 'scan placement';
const worldGroup = new THREE.Group();
worldGroup.name = 'scan (world frame, z up)';
worldGroup.rotation.x = -Math.PI / 2;
scanPlace.add(worldGroup);
scene.add(scanPlace);
let grid = null; // GridHelper sized to the world

const fileRoot = new THREE.Group();
fileRoot.name = 'opened .glb';
scene.add(fileRoot);

const selectionBox = new THREE.BoxHelper(undefined, COLORS.select);
selectionBox.visible = false;
scene.add(selectionBox);

// ---------------------------------------------------------------------------------------------------------------
// point sets: reused buffers (grown when needed), one THREE.Points for the others, one for new-object points

const SRGB_LUT = new Float32Array(1024);
for (let i = 0; i < 1024; ++i) {
  const c = i / 1023;
  SRGB_LUT[i] = c <= 0.04045 ? c / 12.92 : Math.pow((c + 0.055) / 1.055, 2.4);
}
const toLinear = (c) => SRGB_LUT[Math.max(0, Math.min(1023, Math.round(c * 1023))) | 0];

class PointSet {
  constructor(parent, name, { dim = 1.0 } = {}) {
    this.dim = dim;
    this.normal = this.#makePoints(`${name} points`, MAT.pointsColoured, true);
    this.highlighted = this.#makePoints(`${name} new-object points`, MAT.pointsHighlighted, false);
    this.highlighted.renderOrder = 1;
    parent.add(this.normal, this.highlighted);
    this.count = 0;
    this.highlightCount = 0;
    this.box = new THREE.Box3(); // robust (2nd..98th percentile) box of all points, in the parent's frame
  }

  #makePoints(name, material, colours) {
    const p = new THREE.Points(new THREE.BufferGeometry(), material);
    p.name = name;
    p.frustumCulled = false; // the buffers are reused: their bounds are not kept
    p.userData.capacity = 0;
    p.userData.colours = colours;
    p.visible = false;
    return p;
  }

  #ensure(points, n) {
    if (points.userData.capacity >= n && n > 0) return;
    const cap = Math.max(1024, 1 << Math.ceil(Math.log2(Math.max(1, n))));
    points.geometry.dispose();
    const g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.BufferAttribute(new Float32Array(cap * 3), 3).setUsage(THREE.DynamicDrawUsage));
    if (points.userData.colours)
      g.setAttribute('color', new THREE.BufferAttribute(new Float32Array(cap * 3), 3).setUsage(THREE.DynamicDrawUsage));
    points.geometry = g;
    points.userData.capacity = cap;
  }

  /** Shows the points of a points.bin (Float32Array, 7 floats a point); null clears. */
  set(data) {
    const n = data ? Math.floor(data.length / FLOATS_PER_POINT) : 0;
    let nNew = 0;
    for (let i = 0; i < n; ++i) if (data[i * FLOATS_PER_POINT + 6] >= 0.5) ++nNew;
    const nOld = n - nNew;
    this.#ensure(this.normal, nOld);
    this.#ensure(this.highlighted, nNew);
    const pa = this.normal.geometry.attributes.position.array, ca = this.normal.geometry.attributes.color.array;
    const ha = this.highlighted.geometry.attributes.position.array;
    let a = 0, b = 0;
    const dim = this.dim;
    for (let i = 0; i < n; ++i) {
      const o = i * FLOATS_PER_POINT;
      if (data[o + 6] >= 0.5) {
        ha[3 * b] = data[o]; ha[3 * b + 1] = data[o + 1]; ha[3 * b + 2] = data[o + 2];
        ++b;
      } else {
        pa[3 * a] = data[o]; pa[3 * a + 1] = data[o + 1]; pa[3 * a + 2] = data[o + 2];
        ca[3 * a] = toLinear(data[o + 3]) * dim; ca[3 * a + 1] = toLinear(data[o + 4]) * dim;
        ca[3 * a + 2] = toLinear(data[o + 5]) * dim;
        ++a;
      }
    }
    for (const [p, k] of [[this.normal, nOld], [this.highlighted, nNew]]) {
      p.geometry.setDrawRange(0, k);
      for (const attr of Object.values(p.geometry.attributes)) {
        attr.clearUpdateRanges();
        attr.addUpdateRange(0, k * 3);
        attr.needsUpdate = true;
      }
      p.visible = k > 0;
    }
    this.count = n;
    this.highlightCount = nNew;
    this.box = robustBox(data, n);
  }
}

/** The 2nd..98th percentile box of the points (outliers such as a far wall do not decide the view). */
function robustBox(data, n) {
  const box = new THREE.Box3();
  if (!n) return box;
  const step = Math.max(1, Math.floor(n / 3000));
  const axes = [[], [], []];
  for (let i = 0; i < n; i += step)
    for (let k = 0; k < 3; ++k) {
      const v = data[i * FLOATS_PER_POINT + k];
      if (Number.isFinite(v)) axes[k].push(v);
    }
  if (!axes[0].length) return box;
  const lo = [], hi = [];
  for (let k = 0; k < 3; ++k) {
    const s = axes[k].sort((x, y) => x - y);
    lo.push(s[Math.floor(0.02 * (s.length - 1))]);
    hi.push(s[Math.ceil(0.98 * (s.length - 1))]);
  }
  box.min.fromArray(lo);
  box.max.fromArray(hi);
  return box;
}

function parsePoints(buffer, path) {
  if (buffer.byteLength % (4 * FLOATS_PER_POINT) !== 0)
    throw new Error(`${path}: ${buffer.byteLength} bytes is not a whole number of points (7 float32 = 28 bytes each)`);
  return new Float32Array(buffer); // little-endian, as every browser platform
}

const framePoints = new PointSet(frameRoot, 'frame', { dim: 1.0 });
const scanPoints = new PointSet(worldGroup, 'scan', { dim: 0.55 });

// ---------------------------------------------------------------------------------------------------------------
// line helpers: the camera frustum (OpenCV frame) and the cluster boxes (world frame)

function frustumPositions(cam, depth) {
  const { fx, fy, cx, cy, width, height } = cam;
  const corner = (u, v) => [(u - cx) / fx * depth, (v - cy) / fy * depth, depth];
  const c = [corner(-0.5, -0.5), corner(width - 0.5, -0.5), corner(width - 0.5, height - 0.5), corner(-0.5, height - 0.5)];
  const seg = [];
  for (let i = 0; i < 4; ++i) seg.push([0, 0, 0], c[i], c[i], c[(i + 1) % 4]);
  // a small triangle above the image's top edge marks "up" (−v)
  const up = corner(cx, -0.5 - 0.12 * height);
  seg.push(c[0].map((x, k) => (x + c[1][k]) / 2 + (c[0][k] - c[1][k]) * 0.15), up,
    up, c[1].map((x, k) => (x + c[0][k]) / 2 + (c[1][k] - c[0][k]) * 0.15));
  return new Float32Array(seg.flat());
}

function validCamera(cam) {
  return cam && ['fx', 'fy', 'cx', 'cy', 'width', 'height'].every((k) => Number.isFinite(cam[k])) &&
    cam.fx > 0 && cam.fy > 0 && cam.width > 0 && cam.height > 0;
}

const frustum = new THREE.LineSegments(new THREE.BufferGeometry(), MAT.frustum);
frustum.name = 'camera frustum';
frustum.visible = false;
frameRoot.add(frustum);
const cameraAxes = new THREE.AxesHelper(0.05);
cameraAxes.visible = false;
frameRoot.add(cameraAxes);

function setLineGeometry(lines, positions) {
  lines.geometry.dispose();
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute(positions, 3));
  lines.geometry = g;
}

function clusterPositions(clusters) {
  const out = [];
  for (const c of clusters) {
    if (!Array.isArray(c.min) || !Array.isArray(c.max)) continue;
    const [x0, y0, z0] = c.min, [x1, y1, z1] = c.max;
    if (![x0, y0, z0, x1, y1, z1].every(Number.isFinite)) continue;
    const p = [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0], [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]];
    for (const [a, b] of [[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4], [0, 4], [1, 5], [2, 6], [3, 7]])
      out.push(...p[a], ...p[b]);
  }
  return new Float32Array(out);
}
const clusterLines = new THREE.LineSegments(new THREE.BufferGeometry(), MAT.clusters);
clusterLines.name = 'new-object clusters';
worldGroup.add(clusterLines);

// the sensor of the scan: axes (x red, y green, z blue) and a small cone along its z
const sensor = new THREE.Group();
sensor.name = 'sensor (T_world_sensor)';
sensor.matrixAutoUpdate = false;
sensor.add(new THREE.AxesHelper(0.15));
{
  const g = new THREE.ConeGeometry(0.03, 0.08, 16, 1, true);
  g.rotateX(-Math.PI / 2); // apex towards -z ...
  g.translate(0, 0, 0.04); // ... at the origin, opening along +z (the viewing direction)
  const cone = new THREE.Mesh(g, new THREE.MeshBasicMaterial({ color: COLORS.frustum, wireframe: true }));
  sensor.add(cone);
}
sensor.visible = false;
worldGroup.add(sensor);

/** Row-major 4x4 (16 numbers) as a Matrix4, or null when it is not one. */
function matrixOf(T) {
  if (!Array.isArray(T) || T.length !== 16 || !T.every(Number.isFinite)) return null;
  return new THREE.Matrix4().set(...T);
}

// ---------------------------------------------------------------------------------------------------------------
// models: one GLTF a URL (cached), a pool of clones a URL (reused across updates)

const loader = new GLTFLoader();
const modelCache = new Map(); // path -> Promise<Object3D template>
const instancePool = new Map(); // path -> Object3D[]

// the state's "models" list (class_id, url, sha256), where the server gives it: a model uploaded again under the same
// URL has a new sha256, so the cache key changes and the new model is fetched
let modelDigests = new Map(); // path -> sha256
function setModelDigests(models) {
  modelDigests = new Map();
  if (!Array.isArray(models)) return;
  for (const m of models) if (m && m.url && m.sha256) modelDigests.set(modelPath(m.url), String(m.sha256));
}

function loadModel(path, what) {
  const key = `${path}#${modelDigests.get(path) ?? ''}`;
  let p = modelCache.get(key);
  if (!p) {
    p = (async () => {
      const res = await fetchChecked(path, what);
      const buf = await res.arrayBuffer();
      let gltf;
      try {
        gltf = await loader.parseAsync(buf, '');
      } catch (e) {
        throw new Error(`${what}: ${path} is not a readable glTF: ${errorText(e)}`);
      }
      const t = gltf.scene || gltf.scenes?.[0];
      if (!t) throw new Error(`${what}: ${path} has no scene`);
      t.updateMatrixWorld(true);
      return t;
    })();
    modelCache.set(key, p);
    p.catch(() => modelCache.delete(key)); // retried on the next update
  }
  return p;
}

function modelPath(url) {
  const u = new URL(url, location.href);
  return u.origin === location.origin ? u.pathname + u.search : u.href;
}

// ---------------------------------------------------------------------------------------------------------------
// the world of the scan

let worldInstance = null;
let worldPath = null;

function setWorld(path, template) {
  if (worldPath === path && worldInstance) return;
  if (worldInstance) {
    worldGroup.remove(worldInstance);
    worldInstance.traverse((o) => { if (o.userData.hvsOwnGeometry) o.geometry.dispose(); });
  }
  worldInstance = null;
  worldPath = path;
  if (!template) return;
  const w = template.clone(true);
  w.name = 'known world';
  const edges = [];
  w.traverse((o) => {
    if (o.isMesh) {
      o.material = MAT.world;
      o.renderOrder = 3;
      edges.push(o);
    } else if (o.isPoints) o.material = MAT.worldPoints;
    else if (o.isLine) o.material = MAT.worldEdges;
  });
  for (const m of edges) { // crisp outlines of the world's creases, so the translucent world still reads
    const e = new THREE.LineSegments(new THREE.EdgesGeometry(m.geometry, 30), MAT.worldEdges);
    e.userData.hvsOwnGeometry = true;
    e.renderOrder = 3;
    m.add(e);
  }
  worldGroup.add(w);
  worldInstance = w;
}

// ---------------------------------------------------------------------------------------------------------------
// loading a state: everything is fetched first, then the scene is changed in one step (no half-shown states)

async function fetchPoints(path, what) {
  const res = await fetchChecked(path, what);
  return parsePoints(await res.arrayBuffer(), path);
}

async function fetchImage(path, what) {
  const res = await fetchChecked(path, what);
  const blob = await res.blob();
  return URL.createObjectURL(blob);
}

async function prepareFrame(frame, errors) {
  if (!frame) return null;
  const out = { frame, objects: [], points: null, overlay: null, depthError: null };
  const jobs = [];
  const objects = Array.isArray(frame.objects) ? frame.objects : [];
  objects.forEach((o, i) => {
    const entry = { o, template: null, matrix: matrixOf(o.T_cam_model), error: null };
    out.objects.push(entry);
    const label = `object ${o.index ?? i} (${o.class_id ?? '?'})`;
    if (!entry.matrix) {
      entry.error = 'bad pose';
      errors.push(`frame ${frame.frame_id ?? ''}: ${label} has no valid T_cam_model (16 finite numbers, row-major)`);
      return;
    }
    const url = o.model_url || (o.class_id ? `/api/models/${o.class_id}.glb` : null);
    if (!url) {
      entry.error = 'no model';
      errors.push(`frame ${frame.frame_id ?? ''}: ${label} has neither model_url nor class_id`);
      return;
    }
    jobs.push(loadModel(modelPath(url), `model of ${label}`).then((t) => { entry.template = t; entry.path = modelPath(url); },
      (e) => { entry.error = 'model not loaded'; errors.push(errorText(e)); }));
  });
  if (frame.points_url)
    jobs.push(fetchPoints(frame.points_url, 'frame points').then((p) => { out.points = p; }, (e) => errors.push(errorText(e))));
  if (frame.overlay_url)
    jobs.push(fetchImage(frame.overlay_url, 'overlay').then((u) => { out.overlay = u; }, (e) => errors.push(errorText(e))));
  if (frame.depth_error_url)
    jobs.push(fetchImage(frame.depth_error_url, 'depth-error image').then((u) => { out.depthError = u; },
      (e) => errors.push(errorText(e))));
  await Promise.all(jobs);
  return out;
}

async function prepareScan(scan, errors) {
  if (!scan) return null;
  const out = { scan, world: null, worldPath: null, points: null, sensor: matrixOf(scan.T_world_sensor) };
  const jobs = [];
  if (scan.T_world_sensor != null && !out.sensor)
    errors.push(`scan ${scan.scan_id ?? ''}: T_world_sensor is not 16 finite numbers (row-major 4x4)`);
  const wurl = scan.world_url || (scan.world_class_id ? `/api/models/${scan.world_class_id}.glb` : null);
  if (wurl) {
    out.worldPath = modelPath(wurl);
    jobs.push(loadModel(out.worldPath, `known world ${scan.world_class_id ?? ''}`).then((t) => { out.world = t; },
      (e) => errors.push(errorText(e))));
  }
  if (scan.points_url)
    jobs.push(fetchPoints(scan.points_url, 'scan points').then((p) => { out.points = p; }, (e) => errors.push(errorText(e))));
  await Promise.all(jobs);
  return out;
}

let shown = { version: null, frame: null, scan: null, accepted: 0, highlighted: 0, objects: [] };
let objectUrls = { overlay: null, depthError: null };

function applyFrame(fd) {
  // objects: hide the pool, then take instances in order
  for (const list of instancePool.values()) for (const inst of list) { inst.visible = false; inst.userData.inUse = false; }
  const shownObjects = [];
  let accepted = 0;
  if (fd) {
    const used = new Map();
    for (const e of fd.objects) {
      if (!e.template) { shownObjects.push({ o: e.o, inst: null, error: e.error }); continue; }
      let list = instancePool.get(e.path);
      if (!list) instancePool.set(e.path, (list = []));
      const k = used.get(e.path) ?? 0;
      used.set(e.path, k + 1);
      let inst = list[k];
      if (!inst || inst.userData.template !== e.template) {
        if (inst) objectsGroup.remove(inst);
        inst = e.template.clone(true);
        inst.userData.template = e.template;
        inst.matrixAutoUpdate = false;
        list[k] = inst;
        objectsGroup.add(inst);
      }
      const acc = e.o.accepted === true;
      inst.matrix.copy(e.matrix);
      inst.matrixWorldNeedsUpdate = true;
      paintVerdict(inst, acc);
      inst.userData.inUse = true;
      inst.userData.accepted = acc;
      inst.userData.hvs = e.o;
      inst.name = `${e.o.class_id ?? 'object'} #${e.o.index ?? ''}`;
      inst.visible = acc || showRejected();
      if (acc) ++accepted;
      shownObjects.push({ o: e.o, inst, error: null });
    }
    // a pool bigger than needed keeps its spare (hidden) instances for the next frames
  }
  framePoints.set(fd?.points ?? null);
  const cam = fd?.frame?.camera;
  if (fd && validCamera(cam)) {
    let depth = 0.5;
    const zs = shownObjects.filter((s) => s.inst).map((s) => s.o.T_cam_model[11]).filter((z) => z > 0);
    if (zs.length) depth = Math.min(3, Math.max(0.2, Math.max(...zs) * 1.15));
    setLineGeometry(frustum, frustumPositions(cam, depth));
    frustum.visible = true;
    cameraAxes.visible = true;
    frustum.userData.depth = depth;
  } else {
    frustum.visible = false;
    cameraAxes.visible = false;
  }
  return { shownObjects, accepted };
}

function applyScan(sd) {
  if (!sd) {
    setWorld(null, null);
    scanPoints.set(null);
    sensor.visible = false;
    setLineGeometry(clusterLines, new Float32Array(0));
    return;
  }
  setWorld(sd.world ? sd.worldPath : null, sd.world);
  scanPoints.set(sd.points);
  if (sd.sensor) {
    sensor.matrix.copy(sd.sensor);
    sensor.matrixWorldNeedsUpdate = true;
    sensor.visible = true;
  } else sensor.visible = false;
  setLineGeometry(clusterLines, clusterPositions(Array.isArray(sd.scan.clusters) ? sd.scan.clusters : []));
}

/** Box (in scene coordinates) of what one part shows: objects, points, frustum. */
function partBox(part) {
  const box = new THREE.Box3();
  part.updateMatrixWorld(true);
  if (part === frameRoot) {
    for (const o of objectsGroup.children) if (o.visible) box.expandByObject(o);
    if (framePoints.count) box.union(framePoints.box.clone().applyMatrix4(frameRoot.matrixWorld));
    if (frustum.visible) box.expandByObject(frustum);
  } else if (part === scanPlace) {
    if (worldInstance) box.expandByObject(worldInstance);
    if (scanPoints.count) box.union(scanPoints.box.clone().applyMatrix4(worldGroup.matrixWorld));
    if (sensor.visible) box.expandByObject(sensor);
  } else box.expandByObject(part);
  return box;
}

/** Puts the scan beside the frame's content (x), so they do not overlap; steps of 0.5 m keep it steady. */
function layoutScan(hasFrame, hasScan) {
  scanPlace.position.set(0, 0, 0);
  if (!hasScan) {
    if (!hasFrame) setGrid(1); // an empty state: a 1 m floor grid, so the view is not a blank canvas
    return;
  }
  if (hasFrame) {
    const fb = partBox(frameRoot), sb = partBox(scanPlace);
    if (!fb.isEmpty() && !sb.isEmpty()) {
      const gap = 0.25 * Math.max(fb.getSize(new THREE.Vector3()).length(), 0.2);
      scanPlace.position.x = Math.ceil((fb.max.x - sb.min.x + gap) / 0.5) * 0.5;
    }
  }
  // the grid: the world's z = 0 plane around the scan's content
  const sb = partBox(scanPlace);
  let size = 2;
  const c = new THREE.Vector3();
  if (!sb.isEmpty()) {
    const s = sb.getSize(new THREE.Vector3());
    size = Math.max(1, Math.ceil(Math.max(s.x, s.z) * 1.3));
    sb.getCenter(c).sub(scanPlace.position);
  }
  setGrid(size, c.x, c.z);
}

function setGrid(size, x = 0, z = 0) {
  const key = `${size}`;
  if (!grid || grid.userData.key !== key) {
    if (grid) { scanPlace.remove(grid); grid.geometry.dispose(); grid.material.dispose(); }
    grid = new THREE.GridHelper(size, Math.min(100, size * 10), 0x4a5260, 0x2c323a);
    grid.userData.key = key;
    grid.renderOrder = -1;
    scanPlace.add(grid);
  }
  grid.position.set(Math.round(x * 10) / 10, 0, Math.round(z * 10) / 10);
}

// ---------------------------------------------------------------------------------------------------------------
// the view

let lastFit = null;

function contentBox(which = 'all') {
  const box = new THREE.Box3();
  if (fileRoot.visible && fileRoot.children.length) {
    fileRoot.updateMatrixWorld(true);
    fileRoot.traverse((o) => {
      if (!o.visible || !o.geometry) return;
      if (o.isPoints && o.geometry.attributes.position) {
        const a = o.geometry.attributes.position;
        const n = a.count, data = new Float32Array(n * FLOATS_PER_POINT);
        for (let i = 0; i < n; ++i) { data[i * 7] = a.getX(i); data[i * 7 + 1] = a.getY(i); data[i * 7 + 2] = a.getZ(i); }
        box.union(robustBox(data, n).applyMatrix4(o.matrixWorld));
      } else box.expandByObject(o);
    });
    return box;
  }
  if (frameRoot.visible && which !== 'scan') box.union(partBox(frameRoot));
  if (scanPlace.visible && which !== 'frame') box.union(partBox(scanPlace));
  return box;
}

function fitView(force = false, which = 'all') {
  const box = contentBox(which);
  const center = new THREE.Vector3(), size = new THREE.Vector3();
  let radius;
  if (box.isEmpty()) {
    center.set(0, 0, 0);
    radius = 0.6;
  } else {
    box.getCenter(center);
    radius = Math.max(0.05, box.getSize(size).length() / 2);
  }
  if (!force && lastFit && lastFit.center.distanceTo(center) < 0.1 * lastFit.radius &&
      Math.abs(lastFit.radius - radius) < 0.2 * lastFit.radius) return; // steady while the content hardly changes
  lastFit = { center: center.clone(), radius };
  const fov = THREE.MathUtils.degToRad(50);
  const dist = (radius / Math.sin(fov / 2)) * 0.95;
  const dir = new THREE.Vector3(0.35, 0.5, 1).normalize();
  camera.fov = 50;
  camera.position.copy(center).addScaledVector(dir, dist);
  camera.near = Math.max(0.001, dist / 200);
  camera.far = dist * 200;
  camera.updateProjectionMatrix();
  controls.target.copy(center);
  controls.update();
  requestRender();
}

function cameraView() {
  const cam = fileMode ? fileCamera : shown.frame?.camera;
  if (!validCamera(cam)) return;
  // the frame's camera sits at the origin looking down -z (frameRoot, or the file's hvs_camera_frame)
  // the whole image in view: the vertical field of the camera, or wider where the canvas is narrower than the image
  const half = Math.max(cam.height / (2 * cam.fy), cam.width / (2 * cam.fx) / camera.aspect);
  camera.fov = THREE.MathUtils.radToDeg(2 * Math.atan(half));
  camera.position.set(0, 0, 0.0001);
  const d = frustum.userData.depth ?? 0.5;
  camera.near = 0.01;
  camera.far = 200;
  camera.updateProjectionMatrix();
  controls.target.set(0, 0, -d);
  controls.update();
  userMoved = true;
  requestRender();
}

// ---------------------------------------------------------------------------------------------------------------
// the panel

const fmt = (v, digits) => (typeof v === 'number' && Number.isFinite(v) ? v.toFixed(digits) : '–');
const text = (v) => (v === null || v === undefined || v === '' ? '–' : String(v));

function cell(tr, value, cls) {
  const td = document.createElement('td');
  td.textContent = value;
  if (cls) td.className = cls;
  tr.appendChild(td);
  return td;
}

/** rows: [{o (object JSON or extras), inst (Object3D or null), error}] */
function fillTable(rows) {
  const tbody = $('hvs-verifications').tBodies[0];
  tbody.textContent = '';
  const sorted = rows.map((r, i) => ({ ...r, i })).sort((a, b) => (a.o.rank ?? a.i) - (b.o.rank ?? b.i));
  for (const r of sorted) {
    const o = r.o;
    const tr = document.createElement('tr');
    const acc = o.accepted === true || o.verdict === 'accepted';
    tr.className = (acc ? 'accepted' : 'rejected') + (r.inst ? '' : ' missing');
    cell(tr, text(o.rank ?? r.i), 'num');
    cell(tr, text(o.class_id ?? (o.obj_id !== undefined ? `obj_${String(o.obj_id).padStart(6, '0')}` : null)));
    cell(tr, acc ? 'accepted' : text(o.verdict ?? 'rejected'), 'verdict');
    const reason = cell(tr, text(o.reason) + (r.error ? ` (${r.error})` : ''), 'reason');
    reason.title = [o.reason, o.detail].filter(Boolean).join(': ');
    cell(tr, fmt(o.score, 3), 'num');
    cell(tr, fmt(o.marginal, Math.abs(o.marginal) >= 1000 ? 0 : 1), 'num');
    cell(tr, fmt(o.min_site_ncc, 2), 'num');
    if (r.inst) {
      tr.addEventListener('mouseenter', () => select(r.inst));
      tr.addEventListener('mouseleave', () => select(null));
    }
    tbody.appendChild(tr);
  }
}

function select(obj) {
  if (obj && obj.visible) {
    selectionBox.setFromObject(obj);
    selectionBox.visible = true;
  } else selectionBox.visible = false;
  requestRender();
}

function setImage(img, url, key) {
  const old = objectUrls[key];
  objectUrls[key] = url;
  if (url) img.src = url;
  else img.removeAttribute('src');
  img.hidden = !url;
  if (old && old !== url) URL.revokeObjectURL(old);
}

function fillFramePanel(frame, counts, glbUrl) {
  $('hvs-frame-empty').hidden = !!frame;
  $('hvs-frame-info').hidden = !frame;
  if (frame) {
    $('hvs-frame-id').textContent = text(frame.frame_id) + (frame.sequence !== undefined ? `  (seq ${frame.sequence})` : '');
    $('hvs-frame-time').textContent = text(frame.time);
    $('hvs-scene-score').textContent = fmt(frame.scene_score, 1);
    $('hvs-frame-counts').textContent = `${counts.accepted} accepted of ${counts.total}`;
    $('hvs-frame-points').textContent = counts.points === null ? '–' : String(counts.points);
  }
  $('hvs-downloads').hidden = !glbUrl;
  if (glbUrl) {
    const a = $('hvs-glb-link');
    a.href = withToken(glbUrl);
    a.download = `${String(frame?.frame_id ?? frame?.key ?? 'scene').replace(/[^A-Za-z0-9_.-]+/g, '_')}_scene.glb`;
  }
}

function fillScanPanel(scan, shownPoints, shownNew) {
  $('hvs-scan-empty').hidden = !!scan;
  $('hvs-scan-info').hidden = !scan;
  const table = $('hvs-clusters');
  const tbody = table.tBodies[0];
  tbody.textContent = '';
  const clusters = scan && Array.isArray(scan.clusters) ? scan.clusters : [];
  table.hidden = !clusters.length;
  if (!scan) return;
  $('hvs-scan-id').textContent = text(scan.scan_id) + (scan.sequence !== undefined ? `  (seq ${scan.sequence})` : '');
  $('hvs-scan-world').textContent = text(scan.world_class_id);
  $('hvs-scan-points').textContent = `${shownPoints} shown` + (scan.points !== undefined ? ` (state: ${scan.points})` : '');
  $('hvs-scan-new').textContent = `${text(scan.new_points)} (${shownNew} shown)`;
  $('hvs-scan-clusters').textContent = String(clusters.length);
  clusters.forEach((c, i) => {
    const tr = document.createElement('tr');
    cell(tr, String(i), 'num');
    cell(tr, text(c.points), 'num');
    cell(tr, Array.isArray(c.centroid) ? c.centroid.map((v) => fmt(v, 3)).join(', ') : '–');
    cell(tr, Array.isArray(c.min) && Array.isArray(c.max) ? c.max.map((v, k) => fmt(v - c.min[k], 3)).join(' × ') : '–');
    tbody.appendChild(tr);
  });
}

function setLive(cls, label) {
  const el = $('hvs-live');
  el.className = `live ${cls}`;
  el.textContent = label;
}

function setMarkers({ ready, version, objects, highlighted }) {
  if (version !== undefined) root.dataset.version = version === null ? '' : String(version);
  if (objects !== undefined) root.dataset.objects = String(objects);
  if (highlighted !== undefined) root.dataset.highlighted = String(highlighted);
  root.dataset.ready = ready ? '1' : '0';
}

// ---------------------------------------------------------------------------------------------------------------
// live state

const showRejected = () => $('hvs-show-rejected').checked;
let fileMode = false;
let busy = false;
let again = false;
let announced = -Infinity;

const stats = { loads: 0, lastLoadMs: 0 };

async function loadState() {
  root.dataset.ready = '0';
  const t0 = performance.now();
  let st;
  try {
    const res = await fetchChecked('/api/state', 'state');
    st = await res.json();
  } catch (e) {
    clearErrors();
    reportError(errorText(e));
    return;
  }
  if (!st || typeof st !== 'object' || !('version' in st)) {
    clearErrors();
    reportError('state: /api/state is not a state object with a "version"');
    return;
  }
  const errors = [];
  setModelDigests(st.models);
  const [fd, sd] = await Promise.all([prepareFrame(st.frame ?? null, errors), prepareScan(st.scan ?? null, errors)]);
  if (fileMode) { // a file was opened meanwhile: drop this state (its images too)
    for (const u of [fd?.overlay, fd?.depthError]) if (u) URL.revokeObjectURL(u);
    return;
  }
  const { shownObjects, accepted } = applyFrame(fd);
  applyScan(sd);
  const highlighted = framePoints.highlightCount + scanPoints.highlightCount;
  const hadFrame = !!shown.frame, hadScan = !!shown.scan, first = shown.version === null;
  shown = { version: st.version, frame: st.frame ?? null, scan: st.scan ?? null, accepted, highlighted, objects: shownObjects };

  layoutScan(!!fd, !!sd);
  if (grid) grid.visible = !!sd || !fd;
  fillFramePanel(st.frame ?? null, { accepted, total: shownObjects.length, points: fd?.points ? framePoints.count : null },
    st.frame?.glb_url ?? null);
  fillTable(shownObjects);
  $('hvs-images').hidden = !(fd && (fd.overlay || fd.depthError));
  setImage($('hvs-overlay'), fd?.overlay ?? null, 'overlay');
  setImage($('hvs-depth-error'), fd?.depthError ?? null, 'depthError');
  fillScanPanel(st.scan ?? null, scanPoints.count, scanPoints.highlightCount);
  $('hvs-version').textContent = String(st.version);
  selectionBox.visible = false;

  const kindsChanged = first || hadFrame !== !!fd || hadScan !== !!sd;
  if (!userMoved || kindsChanged) fitView(kindsChanged);
  applyVisibility();
  renderNow(); // drawn before the markers say ready

  clearErrors();
  for (const e of errors) reportError(e);
  stats.loads += 1;
  stats.lastLoadMs = Math.round(performance.now() - t0);
  setMarkers({ ready: errors.length === 0, version: st.version, objects: accepted, highlighted });
}

async function refresh() {
  if (busy) { again = true; return; }
  busy = true;
  try {
    do {
      again = false;
      await loadState();
    } while (again && !fileMode && announced !== shown.version);
  } catch (e) {
    reportError(`showing the state failed: ${errorText(e)}`);
  } finally {
    busy = false;
  }
}

let events = null;
let eventsRetry = null;
function connectEvents() {
  if (events) events.close();
  events = new EventSource(withToken('/api/events'));
  const onVersion = (e) => {
    let v;
    try { v = JSON.parse(e.data).version; } catch { v = undefined; }
    if (!Number.isFinite(v)) {
      reportError(`live updates: ${e.type} event without a numeric version: ${String(e.data).slice(0, 100)}`);
      return;
    }
    // "hello" starts every (re)connection: a restarted server counts from 0 again, so any other version is news
    const hello = e.type === 'hello';
    announced = hello ? v : Math.max(announced, v);
    if (!fileMode) setLive('on', 'live');
    if (fileMode) return;
    if (shown.version === null || root.dataset.error || (hello ? v !== shown.version : v > shown.version)) refresh();
  };
  events.addEventListener('hello', onVersion);
  events.addEventListener('update', onVersion);
  events.onopen = () => { if (!fileMode) setLive('on', 'live'); };
  events.onerror = () => {
    if (events.readyState === EventSource.CLOSED) { // refused (e.g. 401): the browser will not retry by itself
      setLive('error', 'live updates refused');
      clearTimeout(eventsRetry);
      eventsRetry = setTimeout(connectEvents, 5000);
    } else setLive('off', 'reconnecting…'); // the browser reconnects by itself
  };
}

// ---------------------------------------------------------------------------------------------------------------
// offline: a scene .glb as hvs writes it (root "hvs_camera_frame", object nodes with extras.hvs, camera, points)

let fileCamera = null;
let fileOwned = { geometries: new Set(), materials: new Set(), textures: new Set() };

function clearFile() {
  for (const c of [...fileRoot.children]) fileRoot.remove(c);
  for (const g of fileOwned.geometries) g.dispose();
  for (const m of fileOwned.materials) m.dispose();
  for (const t of fileOwned.textures) t.dispose();
  fileOwned = { geometries: new Set(), materials: new Set(), textures: new Set() };
  fileCamera = null;
}

function own(o) {
  if (o.geometry) fileOwned.geometries.add(o.geometry);
  const mats = Array.isArray(o.material) ? o.material : o.material ? [o.material] : [];
  for (const m of mats) {
    if (Object.values(MAT).includes(m)) continue;
    fileOwned.materials.add(m);
    for (const v of Object.values(m)) if (v && v.isTexture) fileOwned.textures.add(v);
  }
}

async function openGlb(file) {
  fileMode = true;
  root.dataset.ready = '0';
  root.dataset.source = 'file';
  let gltf;
  try {
    const buf = await file.arrayBuffer();
    gltf = await loader.parseAsync(buf, '');
  } catch (e) {
    clearErrors();
    reportError(`cannot read ${file.name} as glTF binary: ${errorText(e)}`);
    return;
  }
  clearFile();
  clearErrors();
  const sceneRoot = gltf.scene;
  sceneRoot.traverse(own);
  const frameNode = sceneRoot.getObjectByName('hvs_camera_frame') ?? sceneRoot;
  const rows = [];
  let accepted = 0, points = 0;
  sceneRoot.traverse((n) => {
    const hvs = n.userData?.hvs;
    if (n.isPoints) { n.material.size = 2; points += n.geometry.attributes.position?.count ?? 0; }
    if (!hvs) return;
    if (hvs.fx !== undefined && validCamera(hvs)) { fileCamera = hvs; return; }
    if (hvs.verdict !== undefined || hvs.class_id !== undefined || hvs.obj_id !== undefined) {
      const acc = hvs.verdict === undefined ? true : hvs.verdict === 'accepted';
      let drawable = false;
      n.traverse((c) => { if (c.isMesh || c.isPoints || c.isLine) drawable = true; });
      if (drawable) paintVerdict(n, acc);
      if (acc && drawable) ++accepted;
      const ex = { ...hvs, accepted: acc, reason: hvs.reason ?? hvs.verdict ?? (acc ? 'accepted' : '') };
      rows.push({ o: ex, inst: drawable ? n : null, error: drawable ? null : 'no mesh' });
    }
  });
  if (fileCamera) {
    const depth = 0.5;
    const f = new THREE.LineSegments(new THREE.BufferGeometry(), MAT.frustum);
    setLineGeometry(f, frustumPositions(fileCamera, depth));
    fileOwned.geometries.add(f.geometry);
    f.name = 'camera frustum';
    frameNode.add(f);
    frustum.userData.depth = depth;
  }
  fileRoot.add(sceneRoot);
  fileRoot.visible = true;
  frameRoot.visible = false;
  scanPlace.visible = false;
  selectionBox.visible = false;

  const sx = (gltf.scenes?.[0] ?? sceneRoot).userData?.hvs ?? {};
  const frameInfo = {
    frame_id: sx.frame_id ?? (sx.scene_id !== undefined ? `scene ${sx.scene_id}, image ${sx.im_id}` : file.name),
    time: sx.time ?? null,
    scene_score: sx.scene_score,
  };
  fillFramePanel(frameInfo, { accepted, total: rows.length, points: points || null }, null);
  fillTable(rows);
  fillScanPanel(null, 0, 0);
  $('hvs-images').hidden = true;
  setImage($('hvs-overlay'), null, 'overlay');
  setImage($('hvs-depth-error'), null, 'depthError');
  $('hvs-file-banner').hidden = false;
  $('hvs-file-name').textContent = file.name;
  setLive('file', 'file (live paused)');
  fitView(true);
  renderNow();
  root.dataset.fileSerial = String((Number(root.dataset.fileSerial) || 0) + 1);
  setMarkers({ ready: true, objects: accepted, highlighted: 0 });
}

function backToLive() {
  clearFile();
  fileMode = false;
  delete root.dataset.source;
  fileRoot.visible = false;
  frameRoot.visible = true;
  scanPlace.visible = true;
  $('hvs-file-banner').hidden = true;
  $('hvs-open-glb').value = '';
  setLive(events && events.readyState === EventSource.OPEN ? 'on' : 'off', events && events.readyState === EventSource.OPEN ? 'live' : 'connecting…');
  shown.version = null; // show the state again even when it did not change
  lastFit = null;
  refresh();
}

// ---------------------------------------------------------------------------------------------------------------
// controls of the page

function applyVisibility() {
  const rej = showRejected();
  for (const list of instancePool.values())
    for (const inst of list) inst.visible = inst.userData.inUse && (inst.userData.accepted || rej);
  framePoints.normal.visible = $('hvs-show-frame-points').checked && framePoints.count - framePoints.highlightCount > 0;
  framePoints.highlighted.visible = $('hvs-show-frame-points').checked && framePoints.highlightCount > 0;
  worldGroup.visible = $('hvs-show-scan').checked;
  if (worldInstance) worldInstance.visible = $('hvs-show-world').checked;
  if (grid) grid.visible = (!!shown.scan && $('hvs-show-scan').checked) || (!shown.frame && !shown.scan);
  requestRender();
}
for (const id of ['hvs-show-rejected', 'hvs-show-frame-points', 'hvs-show-scan', 'hvs-show-world'])
  $(id).addEventListener('change', applyVisibility);
$('hvs-fit').addEventListener('click', () => { userMoved = false; fitView(true); });
$('hvs-fit-frame').addEventListener('click', () => { userMoved = true; fitView(true, 'frame'); });
$('hvs-fit-scan').addEventListener('click', () => { userMoved = true; fitView(true, 'scan'); });
$('hvs-camera-view').addEventListener('click', cameraView);
$('hvs-back-live').addEventListener('click', backToLive);
$('hvs-open-glb').addEventListener('change', (e) => {
  const f = e.target.files?.[0];
  if (f) openGlb(f).catch((err) => reportError(`opening ${f.name} failed: ${errorText(err)}`));
});
window.addEventListener('keydown', (e) => {
  if (e.target instanceof HTMLInputElement) return;
  if (e.key === 'f' || e.key === 'F') { userMoved = false; fitView(true); }
  if (e.key === 'c' || e.key === 'C') cameraView();
});

// for tests and debugging in the console
window.hvsViewer = {
  get state() { return shown; },
  memory: () => ({ ...renderer.info.memory, programs: renderer.info.programs?.length ?? 0, models: modelCache.size,
    loads: stats.loads, last_load_ms: stats.lastLoadMs }),
  fit: () => fitView(true),
  refresh,
  scene,
};

resize();
fitView(true);
refresh();
connectEvents();
