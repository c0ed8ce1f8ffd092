// crumple viewer: draws every car's current mesh with a heat map of its
// displacement from rest, fed by the viewer's WebSocket (/ws). The binary
// messages are documented in client/src/view/scene.rs; the colour scale in
// client/src/view/heat.rs (heat() below is the same function).
'use strict';

const KIND = { INFO: 0, MODEL: 1, CAR: 2, RANGES: 3, POSES: 4, READY: 5 };
const PROTOCOL = 1;

const params = new URLSearchParams(location.search);
const num = (k) => (params.has(k) && isFinite(Number(params.get(k))) ? Number(params.get(k)) : null);
const opts = {
  car: num('car'),
  focus: params.get('focus'), // 'damaged': the car with the largest dent, camera on the dent
  max: num('max'),
  az: num('az'),
  el: num('el'),
  dist: num('dist'),
  hud: params.get('hud') !== '0',
};

const canvas = document.getElementById('view');
const hud = document.getElementById('hud');
const picker = document.getElementById('picker');
const statusEl = document.getElementById('status');
if (!opts.hud) hud.style.display = 'none';

const gl = canvas.getContext('webgl2', { antialias: false, preserveDrawingBuffer: true });

// What tests read (see client/src/view/mod.rs).
const view = {
  ready: false, frames: 0, messages: 0, bytes: 0, rangeVertices: 0,
  picked: null, error: gl ? null : 'no WebGL2', probe: () => probe(),
};
window.crumpleView = view;

// ---- GL setup -------------------------------------------------------------

const VS = `#version 300 es
layout(location = 0) in vec3 a_pos;
layout(location = 1) in float a_disp;
uniform mat4 u_viewProj;
uniform vec3 u_carPos;
uniform vec4 u_carRot;
uniform float u_dispUnit;
uniform float u_posUnit;
out vec3 v_world;
out float v_disp;
vec3 rotate(vec4 q, vec3 v) { return v + 2.0 * cross(q.xyz, cross(q.xyz, v) + q.w * v); }
void main() {
  v_world = rotate(u_carRot, a_pos * u_posUnit) + u_carPos;
  v_disp = a_disp * u_dispUnit;
  gl_Position = u_viewProj * vec4(v_world, 1.0);
}`;

// heat(): displacement 0..max to blue, green (1/3), yellow (2/3), red (1);
// the same stops as crumple_client::view::heat.
const FS = `#version 300 es
precision highp float;
in vec3 v_world;
in float v_disp;
uniform float u_maxDisp;
uniform float u_grey;
out vec4 o_colour;
vec3 heat(float d, float m) {
  float t = (m > 0.0 && d > 0.0) ? min(d / m, 1.0) : 0.0;
  if (t <= 1.0 / 3.0) return mix(vec3(0.0, 0.0, 1.0), vec3(0.0, 1.0, 0.0), t * 3.0);
  if (t <= 2.0 / 3.0) return mix(vec3(0.0, 1.0, 0.0), vec3(1.0, 1.0, 0.0), t * 3.0 - 1.0);
  return mix(vec3(1.0, 1.0, 0.0), vec3(1.0, 0.0, 0.0), t * 3.0 - 2.0);
}
void main() {
  vec3 n = normalize(cross(dFdx(v_world), dFdy(v_world)));
  vec3 l = normalize(vec3(0.4, 0.85, 0.35));
  float light = 0.45 + 0.55 * abs(dot(n, l));
  vec3 c = heat(v_disp, u_maxDisp);
  float y = dot(c, vec3(0.3, 0.5, 0.2));
  c = mix(c, vec3(y * 0.6 + 0.15), u_grey);
  o_colour = vec4(c * light, 1.0);
}`;

const LINE_VS = `#version 300 es
layout(location = 0) in vec3 a_pos;
uniform mat4 u_viewProj;
uniform vec3 u_offset;
void main() { gl_Position = u_viewProj * vec4(a_pos + u_offset, 1.0); }`;
const LINE_FS = `#version 300 es
precision mediump float;
out vec4 o_colour;
void main() { o_colour = vec4(0.27, 0.29, 0.33, 1.0); }`;

function program(vs, fs) {
  const p = gl.createProgram();
  for (const [type, src] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
    const s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    gl.attachShader(p, s);
  }
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
  const u = {};
  const n = gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS);
  for (let i = 0; i < n; i++) {
    const name = gl.getActiveUniform(p, i).name;
    u[name] = gl.getUniformLocation(p, name);
  }
  return { p, u };
}

let carProg = null;
let lineProg = null;
let grid = null;
if (gl) {
  try {
    carProg = program(VS, FS);
    lineProg = program(LINE_VS, LINE_FS);
    grid = makeGrid(100, 5);
  } catch (e) {
    view.error = String(e);
  }
}

function makeGrid(half, step) {
  const v = [];
  // Short segments, one a cell: some GL stacks drop a whole line that
  // crosses the plane of the camera.
  for (let x = -half; x <= half; x += step) {
    for (let t = -half; t < half; t += step) {
      v.push(x, 0, t, x, 0, t + step, t, 0, x, t + step, 0, x);
    }
  }
  const vao = gl.createVertexArray();
  gl.bindVertexArray(vao);
  const b = gl.createBuffer();
  gl.bindBuffer(gl.ARRAY_BUFFER, b);
  gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(v), gl.STATIC_DRAW);
  gl.enableVertexAttribArray(0);
  gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 0, 0);
  gl.bindVertexArray(null);
  return { vao, count: v.length / 3 };
}

// ---- scene ------------------------------------------------------------------

let dispUnit = 1e-4;
let posUnit = 1 / 4096;
let autoStep = 0.05;
let ownCar = null;
const models = new Map(); // id -> { vertices, ibo, count, type }
const cars = new Map(); // id -> { model, vertices, vao, pbo, dbo, pos, disp, pose, maxDisp }
let dirty = true;

function reset() {
  for (const c of cars.values()) {
    gl.deleteVertexArray(c.vao);
    gl.deleteBuffer(c.pbo);
    gl.deleteBuffer(c.dbo);
  }
  for (const m of models.values()) gl.deleteBuffer(m.ibo);
  cars.clear();
  models.clear();
  for (const o of [...picker.options]) if (o.value !== 'all') o.remove();
  view.ready = false;
}

function maxOf(disp) {
  let m = 0;
  for (let i = 0; i < disp.length; i++) if (disp[i] > m) m = disp[i];
  return m * dispUnit;
}

function onMessage(buf) {
  const dv = new DataView(buf);
  if (buf.byteLength < 4) return;
  view.messages++;
  view.bytes += buf.byteLength;
  const u32 = (at) => dv.getUint32(at, true);
  switch (dv.getUint8(0)) {
    case KIND.INFO: {
      if (dv.getUint8(1) !== PROTOCOL) {
        view.error = 'page protocol ' + dv.getUint8(1);
        return;
      }
      reset();
      const own = u32(8);
      ownCar = own === 0xffffffff ? null : own;
      dispUnit = dv.getFloat32(12, true);
      autoStep = dv.getFloat32(16, true) || 0.05;
      posUnit = dv.getFloat32(20, true);
      break;
    }
    case KIND.MODEL: {
      const width = dv.getUint8(1);
      const id = u32(4), vertices = u32(8), count = u32(12);
      const idx = width === 2 ? new Uint16Array(buf, 16, count) : new Uint32Array(buf, 16, count);
      const old = models.get(id);
      if (old) gl.deleteBuffer(old.ibo);
      const ibo = gl.createBuffer();
      gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ibo);
      gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, idx, gl.STATIC_DRAW);
      models.set(id, { vertices, ibo, count, type: width === 2 ? gl.UNSIGNED_SHORT : gl.UNSIGNED_INT });
      break;
    }
    case KIND.CAR: {
      const id = u32(4), model = u32(8), n = u32(12);
      const m = models.get(model);
      if (!m || m.vertices !== n) return;
      if (buf.byteLength < 16 + n * 8) return;
      const codes = new Int16Array(buf, 16, n * 3);
      const pos = new Float32Array(n * 3);
      for (let i = 0; i < n * 3; i++) pos[i] = codes[i] * posUnit;
      const disp = new Uint16Array(buf.slice(16 + n * 6, 16 + n * 8));
      let c = cars.get(id);
      if (!c) {
        c = { vao: gl.createVertexArray(), pbo: gl.createBuffer(), dbo: gl.createBuffer(), pose: null };
        cars.set(id, c);
      }
      Object.assign(c, { model, vertices: n, pos, disp, maxDisp: maxOf(disp) });
      gl.bindVertexArray(c.vao);
      gl.bindBuffer(gl.ARRAY_BUFFER, c.pbo);
      gl.bufferData(gl.ARRAY_BUFFER, codes, gl.DYNAMIC_DRAW);
      gl.enableVertexAttribArray(0);
      gl.vertexAttribPointer(0, 3, gl.SHORT, false, 0, 0);
      gl.bindBuffer(gl.ARRAY_BUFFER, c.dbo);
      gl.bufferData(gl.ARRAY_BUFFER, disp, gl.DYNAMIC_DRAW);
      gl.enableVertexAttribArray(1);
      gl.vertexAttribPointer(1, 1, gl.UNSIGNED_SHORT, false, 0, 0);
      gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, m.ibo);
      gl.bindVertexArray(null);
      refreshPicker();
      break;
    }
    case KIND.RANGES: {
      const c = cars.get(u32(4));
      if (!c) return;
      const ranges = u32(8);
      let at = 12;
      for (let r = 0; r < ranges; r++) {
        if (at + 8 > buf.byteLength) return;
        const start = u32(at), len = u32(at + 4);
        at += 8;
        if (start + len > c.vertices || at + len * 8 > buf.byteLength) return;
        const p = new Int16Array(buf, at, len * 3);
        at += len * 6;
        const d = new Uint16Array(buf, at, len);
        at += len * 2;
        for (let i = 0; i < len * 3; i++) c.pos[start * 3 + i] = p[i] * posUnit;
        c.disp.set(d, start);
        gl.bindBuffer(gl.ARRAY_BUFFER, c.pbo);
        gl.bufferSubData(gl.ARRAY_BUFFER, start * 6, p);
        gl.bindBuffer(gl.ARRAY_BUFFER, c.dbo);
        gl.bufferSubData(gl.ARRAY_BUFFER, start * 2, d);
        view.rangeVertices += len;
      }
      c.maxDisp = maxOf(c.disp);
      if (view.ready) autoFocus();
      refreshPickerLabels();
      break;
    }
    case KIND.POSES: {
      const count = dv.getUint16(2, true);
      for (let i = 0, at = 4; i < count && at + 36 <= buf.byteLength; i++, at += 36) {
        const c = cars.get(u32(at));
        if (!c) continue;
        const f = (k) => dv.getFloat32(at + 4 + k * 4, true);
        c.pose = { p: [f(0), f(1), f(2)], q: [f(3), f(4), f(5), f(6)], rest: (u32(at + 32) & 1) === 1 };
      }
      if (view.ready) autoFocus();
      break;
    }
    case KIND.READY: {
      view.ready = true;
      autoFocus();
      break;
    }
    default:
      return;
  }
  dirty = true;
}

// ---- picking and camera -----------------------------------------------------

const cam = { az: 35, el: 25, dist: 30, target: [0, 0, 0] };
let userMoved = false;

function refreshPicker() {
  const have = new Set([...picker.options].map((o) => o.value));
  for (const id of [...cars.keys()].sort((a, b) => a - b)) {
    if (have.has(String(id))) continue;
    const o = document.createElement('option');
    o.value = String(id);
    picker.appendChild(o);
  }
  refreshPickerLabels();
}

function refreshPickerLabels() {
  for (const o of picker.options) {
    const c = cars.get(Number(o.value));
    if (!c) continue;
    const own = Number(o.value) === ownCar ? ', ours' : '';
    o.textContent = `car ${o.value} (${(c.maxDisp * 100).toFixed(1)} cm${own})`;
  }
  picker.value = view.picked === null ? 'all' : String(view.picked);
}

picker.addEventListener('change', () => {
  view.picked = picker.value === 'all' ? null : Number(picker.value);
  userMoved = true;
  aimAt(view.picked, false);
  dirty = true;
});

function mostDamaged() {
  let best = null;
  for (const [id, c] of cars) if (best === null || c.maxDisp > cars.get(best).maxDisp) best = id;
  return best;
}

// Picks the car the URL asks for, until the user picks one.
function autoFocus() {
  if (userMoved) return;
  let id = null;
  if (opts.car !== null && cars.has(opts.car)) id = opts.car;
  else if (opts.focus === 'damaged') id = mostDamaged();
  view.picked = id;
  aimAt(id, opts.focus === 'damaged');
  refreshPickerLabels();
}

function rotate(q, v) {
  const [x, y, z, w] = q;
  const cx = y * v[2] - z * v[1] + w * v[0];
  const cy = z * v[0] - x * v[2] + w * v[1];
  const cz = x * v[1] - y * v[0] + w * v[2];
  return [v[0] + 2 * (y * cz - z * cy), v[1] + 2 * (z * cx - x * cz), v[2] + 2 * (x * cy - y * cx)];
}

const poseOf = (c) => c.pose || { p: [0, 0, 0], q: [0, 0, 0, 1] };
const toWorld = (c, v) => {
  const pose = poseOf(c);
  const r = rotate(pose.q, v);
  return [r[0] + pose.p[0], r[1] + pose.p[1], r[2] + pose.p[2]];
};

// The car's centre and radius, and the displacement-weighted centre of its
// dent (vertices moved by at least a quarter of its largest dent), car frame.
function carShape(c) {
  const n = c.vertices;
  const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  for (let i = 0; i < n; i++) {
    for (let k = 0; k < 3; k++) {
      const v = c.pos[i * 3 + k];
      if (v < lo[k]) lo[k] = v;
      if (v > hi[k]) hi[k] = v;
    }
  }
  const centre = [0, 1, 2].map((k) => (lo[k] + hi[k]) / 2);
  const radius = Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / 2;
  const cut = Math.max(1, (c.maxDisp / dispUnit) * 0.25);
  let w = 0;
  const dent = [0, 0, 0];
  for (let i = 0; i < n; i++) {
    const d = c.disp[i];
    if (d < cut) continue;
    w += d;
    for (let k = 0; k < 3; k++) dent[k] += d * c.pos[i * 3 + k];
  }
  return { centre, radius, dent: w > 0 ? dent.map((x) => x / w) : null };
}

// Points the orbit camera at car `id` (null: the whole scene); `onDent`
// turns it to look at the car's dent.
function aimAt(id, onDent) {
  const c = id === null ? null : cars.get(id);
  if (!c) {
    const ps = [...cars.values()].map((c) => poseOf(c).p);
    const mean = [0, 1, 2].map((k) => (ps.length ? ps.reduce((s, p) => s + p[k], 0) / ps.length : 0));
    let r = 10;
    for (const p of ps) r = Math.max(r, Math.hypot(p[0] - mean[0], p[2] - mean[2]) + 4);
    cam.target = mean;
    cam.dist = opts.dist ?? r * 1.5;
    cam.az = opts.az ?? cam.az;
    cam.el = opts.el ?? 35;
    return;
  }
  const s = carShape(c);
  cam.target = toWorld(c, s.centre);
  cam.dist = opts.dist ?? s.radius * 2.6;
  if (onDent && s.dent) {
    const tip = toWorld(c, s.dent);
    const dir = [tip[0] - cam.target[0], tip[1] - cam.target[1], tip[2] - cam.target[2]];
    cam.az = opts.az ?? (Math.atan2(dir[2], dir[0]) * 180) / Math.PI;
    cam.el = opts.el ?? 30;
  } else {
    cam.az = opts.az ?? cam.az;
    cam.el = opts.el ?? cam.el;
  }
}

function eye() {
  const az = (cam.az * Math.PI) / 180, el = (cam.el * Math.PI) / 180;
  const t = cam.target;
  return [t[0] + cam.dist * Math.cos(el) * Math.cos(az), t[1] + cam.dist * Math.sin(el),
    t[2] + cam.dist * Math.cos(el) * Math.sin(az)];
}

let drag = null;
canvas.addEventListener('pointerdown', (e) => {
  drag = { x: e.clientX, y: e.clientY };
  canvas.setPointerCapture(e.pointerId);
});
canvas.addEventListener('pointerup', () => { drag = null; });
canvas.addEventListener('pointermove', (e) => {
  if (!drag) return;
  cam.az += (e.clientX - drag.x) * 0.4;
  cam.el = Math.max(-5, Math.min(89, cam.el + (e.clientY - drag.y) * 0.4));
  drag = { x: e.clientX, y: e.clientY };
  userMoved = true;
  dirty = true;
});
canvas.addEventListener('wheel', (e) => {
  e.preventDefault();
  cam.dist = Math.max(1, Math.min(400, cam.dist * Math.exp(e.deltaY * 0.001)));
  userMoved = true;
  dirty = true;
}, { passive: false });

// ---- matrices (column-major) ------------------------------------------------

function perspective(fovy, aspect, near, far) {
  const f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
  return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1, 0, 0, 2 * far * near * nf, 0];
}

function lookAt(e, t, up) {
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const norm = (a) => { const l = Math.hypot(...a) || 1; return a.map((x) => x / l); };
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const z = norm(sub(e, t)), x = norm(cross(up, z)), y = cross(z, x);
  return [x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0, -dot(x, e), -dot(y, e), -dot(z, e), 1];
}

function mul(a, b) {
  const o = new Array(16).fill(0);
  for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) for (let k = 0; k < 4; k++) o[c * 4 + r] += a[k * 4 + r] * b[c * 4 + k];
  return o;
}

let viewProj = null;

function project(p) {
  const m = viewProj;
  const x = m[0] * p[0] + m[4] * p[1] + m[8] * p[2] + m[12];
  const y = m[1] * p[0] + m[5] * p[1] + m[9] * p[2] + m[13];
  const w = m[3] * p[0] + m[7] * p[1] + m[11] * p[2] + m[15];
  if (w <= 0) return null;
  return [((x / w + 1) / 2) * canvas.width, ((1 - y / w) / 2) * canvas.height];
}

// The picked car's screen box and its dent's screen point, device pixels.
function probe() {
  const c = view.picked === null ? null : cars.get(view.picked);
  if (!c || !viewProj) return null;
  const box = [Infinity, Infinity, -Infinity, -Infinity];
  for (let i = 0; i < c.vertices; i++) {
    const s = project(toWorld(c, [c.pos[i * 3], c.pos[i * 3 + 1], c.pos[i * 3 + 2]]));
    if (!s) continue;
    box[0] = Math.min(box[0], s[0]); box[1] = Math.min(box[1], s[1]);
    box[2] = Math.max(box[2], s[0]); box[3] = Math.max(box[3], s[1]);
  }
  const shape = carShape(c);
  const dent = shape.dent ? project(toWorld(c, shape.dent)) : null;
  return { car: view.picked, box, dent, maxDisp: c.maxDisp, scaleMax: scaleMax(), width: canvas.width, height: canvas.height };
}

// The top of the colour scale: ?max=M, else the scene's largest dent rounded
// up to a multiple of autoStep (crumple_client::view::heat::auto_max).
function scaleMax() {
  if (opts.max !== null && opts.max > 0) return opts.max;
  let largest = 0;
  for (const c of cars.values()) largest = Math.max(largest, c.maxDisp);
  return Math.max(1, Math.ceil(largest / autoStep)) * autoStep;
}

// ---- drawing ----------------------------------------------------------------

function draw() {
  const w = canvas.clientWidth, h = canvas.clientHeight;
  if (canvas.width !== w || canvas.height !== h) {
    canvas.width = w;
    canvas.height = h;
    dirty = true;
  }
  if (!dirty || !carProg) return;
  dirty = false;
  gl.viewport(0, 0, canvas.width, canvas.height);
  gl.clearColor(0.082, 0.09, 0.11, 1);
  gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  gl.enable(gl.DEPTH_TEST);
  const proj = perspective((45 * Math.PI) / 180, canvas.width / Math.max(1, canvas.height), 0.1, 1000);
  viewProj = mul(proj, lookAt(eye(), cam.target, [0, 1, 0]));
  gl.useProgram(lineProg.p);
  gl.uniformMatrix4fv(lineProg.u.u_viewProj, false, viewProj);
  // The ground grid follows the camera's target, in whole cells.
  gl.uniform3f(lineProg.u.u_offset, Math.round(cam.target[0] / 5) * 5, 0, Math.round(cam.target[2] / 5) * 5);
  gl.bindVertexArray(grid.vao);
  gl.drawArrays(gl.LINES, 0, grid.count);
  gl.useProgram(carProg.p);
  gl.uniformMatrix4fv(carProg.u.u_viewProj, false, viewProj);
  gl.uniform1f(carProg.u.u_dispUnit, dispUnit);
  gl.uniform1f(carProg.u.u_posUnit, posUnit);
  gl.uniform1f(carProg.u.u_maxDisp, scaleMax());
  for (const [id, c] of cars) {
    const m = models.get(c.model);
    if (!m) continue;
    const pose = poseOf(c);
    gl.uniform3fv(carProg.u.u_carPos, pose.p);
    gl.uniform4fv(carProg.u.u_carRot, pose.q);
    gl.uniform1f(carProg.u.u_grey, view.picked === null || view.picked === id ? 0 : 0.85);
    gl.bindVertexArray(c.vao);
    gl.drawElements(gl.TRIANGLES, m.count, m.type, 0);
  }
  gl.bindVertexArray(null);
  view.frames++;
  document.getElementById('scale-max').textContent = scaleMax().toFixed(2) + ' m';
  statusEl.textContent = `${cars.size} cars · ${view.messages} messages · ${(view.bytes / 1024).toFixed(0)} KiB`;
}

function frame() {
  try {
    draw();
  } catch (e) {
    view.error = String(e);
  }
  requestAnimationFrame(frame);
}

// ---- connection -------------------------------------------------------------

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  ws.binaryType = 'arraybuffer';
  ws.onopen = () => { statusEl.textContent = 'connected'; };
  ws.onmessage = (e) => {
    try {
      onMessage(e.data);
    } catch (err) {
      view.error = String(err);
    }
  };
  ws.onclose = () => {
    statusEl.textContent = 'disconnected; retrying';
    view.ready = false;
    setTimeout(connect, 1000);
  };
}

if (gl && carProg) {
  connect();
  requestAnimationFrame(frame);
} else {
  statusEl.textContent = 'WebGL2 unavailable: ' + view.error;
}
