// pbd's WebXR page: the twin of the cell in the headset, the controllers drive teaching.
//
// Protocol (docs/protocols.md, "The XR page"): the page opens wss://HOST/stream?token=T
// and sends, every XR frame, the pose stream message pbd teach --input ws:// takes
// ({pose, buttons, engaged, stamp}); it receives a "scene" message at connect, "state"
// messages (the twin, and the session's feedback: contact, menu) and binary point clouds.
// A page without the token is refused (close code 1008): it shows nothing, moves nothing.
import * as THREE from 'three';

const GRIP = 1, TRIGGER = 0, STICK = 3, A = 4, B = 5;  // xr-standard gamepad buttons
const PRESSED = 0.5;

const params = new URLSearchParams(location.search);
const token = params.get('token');
const ui = {
  status: document.getElementById('status'),
  pair: document.getElementById('pair'),
  code: document.getElementById('code'),
  enter: document.getElementById('enter'),
};
// What the page is doing, for the person (the panel) and for the page's tests.
const state = window.pbdXr = {
  connected: false, refused: false, scene: false, states: 0, clouds: 0, cloudPoints: 0,
  session: null, frames: 0, sent: 0, pulses: 0, contact: false,
  menu: {open: false, items: [], index: 0}, lastSent: null,
};

// ---------------------------------------------------------------- three.js
const renderer = new THREE.WebGLRenderer({antialias: true, alpha: true});
renderer.setPixelRatio(window.devicePixelRatio);
renderer.setSize(window.innerWidth, window.innerHeight);
renderer.xr.enabled = true;
renderer.xr.setReferenceSpaceType('local-floor');
document.body.appendChild(renderer.domElement);
const scene = new THREE.Scene();
const camera = new THREE.PerspectiveCamera(60, window.innerWidth / window.innerHeight, 0.02, 20);
camera.position.set(0, 1.6, 0.6);
scene.add(new THREE.HemisphereLight(0xffffff, 0x404040, 2.5));
const twin = new THREE.Group();   // the world frame, placed by input_T_world
twin.matrixAutoUpdate = false;
scene.add(twin);
const links = new Map(), objects = new Map(), frames = new Map(), targets = new Map();
let types = {};
const cloud = new THREE.Points(new THREE.BufferGeometry(),
  new THREE.PointsMaterial({size: 0.004, vertexColors: true}));
cloud.frustumCulled = false;
twin.add(cloud);
const path = new THREE.Line(new THREE.BufferGeometry(),
  new THREE.LineBasicMaterial({color: 0x30c0ff}));
path.frustumCulled = false;
twin.add(path);

function placed(object3d, matrix) {
  object3d.matrixAutoUpdate = false;
  object3d.matrix.fromArray(matrix);
  return object3d;
}

function shapeMesh(kind, size, color, opacity = 1) {
  let geometry;
  if (kind === 'box') geometry = new THREE.BoxGeometry(size[0], size[1], size[2]);
  else if (kind === 'cylinder') {
    geometry = new THREE.CylinderGeometry(size[0], size[0], size[1], 24);
    geometry.rotateX(Math.PI / 2);  // URDF cylinders lie along z, three's along y
  } else geometry = new THREE.SphereGeometry(size[0], 16, 12);
  const material = new THREE.MeshStandardMaterial({
    color: new THREE.Color(...color), transparent: opacity < 1, opacity});
  return new THREE.Mesh(geometry, material);
}

function buildScene(msg) {
  const table = shapeMesh('box', msg.table.size, [0.8, 0.75, 0.65], 0.6);
  table.position.set(...msg.table.center);
  twin.add(table);
  for (const name of msg.links) {
    const group = new THREE.Group();
    group.matrixAutoUpdate = false;
    links.set(name, group);
    twin.add(group);
  }
  for (const s of msg.shapes) {
    links.get(s.link)?.add(placed(shapeMesh(s.kind, s.size, s.color), s.pose));
  }
  for (const o of msg.obstacles) {
    twin.add(placed(shapeMesh(o.kind, o.size, [0.59, 0.62, 0.67], 0.45), o.pose));
  }
  types = msg.types;
  state.scene = true;
}

function axes(size) {
  const helper = new THREE.AxesHelper(size);
  helper.matrixAutoUpdate = false;
  return helper;
}

// Keep one node per name in `nodes`: move those named in `poses`, drop the others.
function sync(nodes, poses, make) {
  for (const [name, node] of nodes) {
    if (!(name in poses)) { twin.remove(node); nodes.delete(name); }
  }
  for (const [name, entry] of Object.entries(poses)) {
    let node = nodes.get(name);
    if (!node) { node = make(name, entry); nodes.set(name, node); twin.add(node); }
    node.matrix.fromArray(entry.pose ?? entry);
  }
}

function objectNode(name, entry) {
  const t = types[entry.type] ?? {size: [0.05, 0.05, 0.05], color: [0.7, 0.7, 0.7]};
  const group = new THREE.Group();
  group.matrixAutoUpdate = false;
  const box = shapeMesh('box', t.size, t.color, 0.85);
  box.position.z = t.size[2] / 2;
  group.add(box);
  return group;
}

function applyState(msg) {
  twin.matrix.fromArray(msg.input_T_world);
  for (const [name, pose] of Object.entries(msg.links)) links.get(name)?.matrix.fromArray(pose);
  sync(objects, msg.objects, objectNode);
  sync(frames, msg.frames, () => axes(0.035));
  sync(targets, msg.targets, () => axes(0.07));
  const points = msg.path.flat();
  path.geometry.setAttribute('position', new THREE.Float32BufferAttribute(points, 3));
  const feedback = msg.feedback ?? {};
  if (feedback.contact && !state.contact) pulse(0.8, 80);
  state.contact = !!feedback.contact;
  state.menu.items = feedback.menu ?? [];
  if (state.menu.index >= state.menu.items.length) state.menu.index = 0;
  if (state.menu.open) drawMenu();
  state.states += 1;
}

function applyCloud(buffer) {
  const view = new DataView(buffer);
  const n = view.getUint32(4, true);
  const xyz = new Float32Array(buffer, 8, n * 3);
  const grey = new Uint8Array(buffer, 8 + n * 12, n);
  const rgb = new Uint8Array(n * 3);
  for (let i = 0; i < n; i++) rgb[3 * i] = rgb[3 * i + 1] = rgb[3 * i + 2] = grey[i];
  cloud.geometry.setAttribute('position', new THREE.BufferAttribute(xyz, 3));
  cloud.geometry.setAttribute('color', new THREE.BufferAttribute(rgb, 3, true));
  state.clouds += 1;
  state.cloudPoints = n;
}

// ---------------------------------------------------------------- the stream
let socket = null;

function connect() {
  const query = token ? `?token=${encodeURIComponent(token)}` : '';
  socket = new WebSocket(`wss://${location.host}/stream${query}`);
  socket.binaryType = 'arraybuffer';
  socket.onopen = () => {
    state.connected = true;
    ui.status.textContent = 'paired: the twin is live';
    ui.enter.disabled = false;
  };
  socket.onmessage = (event) => {
    if (typeof event.data !== 'string') { applyCloud(event.data); return; }
    const msg = JSON.parse(event.data);
    if (msg.type === 'scene') buildScene(msg);
    else if (msg.type === 'state') applyState(msg);
  };
  socket.onclose = (event) => {
    state.connected = false;
    ui.enter.disabled = true;
    if (event.code === 1008) {
      state.refused = true;
      ui.status.textContent = 'not paired: type the pairing code pbd printed';
      ui.pair.hidden = false;
      return;
    }
    ui.status.textContent = 'connection lost: reconnecting…';
    setTimeout(connect, 1000);
  };
}

ui.pair.addEventListener('submit', (event) => {
  event.preventDefault();
  const next = new URLSearchParams(location.search);
  next.set('token', ui.code.value.trim());
  location.search = next.toString();
});

// ---------------------------------------------------------------- controllers
let previous = [];  // the buttons' pressed state at the last frame
let stickWas = 0;   // the thumbstick's last vertical direction (-1, 0, 1)

function primary(session) {
  const sources = [...session.inputSources].filter((s) => s.gamepad);
  return sources.find((s) => s.handedness === 'right') ?? sources[0] ?? null;
}

function pulse(intensity, ms) {
  const source = renderer.xr.getSession() && primary(renderer.xr.getSession());
  const actuator = source?.gamepad?.hapticActuators?.[0];
  if (actuator) { actuator.pulse(intensity, ms); state.pulses += 1; }
}

function pressedNow(gamepad) {
  return gamepad.buttons.map((b, i) => (i === GRIP ? b.value > PRESSED : b.pressed));
}

// The buttons pressed this frame, in the teach vocabulary (docs/viewer.md).
function buttonsOf(gamepad) {
  const now = pressedNow(gamepad);
  const rose = (i) => now[i] && !previous[i];
  const out = [];
  if (rose(STICK)) { state.menu.open = !state.menu.open; menu.visible = state.menu.open; }
  if (state.menu.open) {
    const y = gamepad.axes[3] ?? 0;
    const dir = y < -0.5 ? -1 : y > 0.5 ? 1 : 0;
    const count = state.menu.items.length;
    if (dir !== 0 && dir !== stickWas && count) {
      state.menu.index = (state.menu.index + dir + count) % count;
    }
    stickWas = dir;
    if (rose(TRIGGER) && count) {
      out.push(state.menu.items[state.menu.index].button);
      state.menu.open = menu.visible = false;
    }
    drawMenu();
  } else if (rose(TRIGGER)) out.push('keyframe');
  if (rose(A)) out.push('close');
  if (rose(B)) out.push('open');
  previous = now;
  return out;
}

function send(pose, buttons, engaged) {
  if (!socket || socket.readyState !== WebSocket.OPEN) return;
  const p = pose.transform.position, q = pose.transform.orientation;
  const msg = {
    pose: {position: {x: p.x, y: p.y, z: p.z}, orientation: {x: q.x, y: q.y, z: q.z, w: q.w}},
    buttons, engaged, stamp: (performance.timeOrigin + performance.now()) / 1000,
  };
  socket.send(JSON.stringify(msg));
  state.sent += 1;
  state.lastSent = msg;
}

// ---------------------------------------------------------------- the menu
const menuCanvas = document.createElement('canvas');
menuCanvas.width = 512; menuCanvas.height = 320;
const menuTexture = new THREE.CanvasTexture(menuCanvas);
const menu = new THREE.Mesh(new THREE.PlaneGeometry(0.16, 0.1),
  new THREE.MeshBasicMaterial({map: menuTexture, transparent: true}));
menu.visible = false;
scene.add(menu);

function drawMenu() {
  const g = menuCanvas.getContext('2d');
  g.fillStyle = '#101820e0'; g.fillRect(0, 0, 512, 320);
  g.font = '30px sans-serif';
  const items = state.menu.items;
  if (!items.length) { g.fillStyle = '#aaa'; g.fillText('nothing to do here', 20, 50); }
  items.slice(0, 8).forEach((item, i) => {
    g.fillStyle = i === state.menu.index ? '#ffd040' : '#eee';
    g.fillText((i === state.menu.index ? '▶ ' : '   ') + item.label, 16, 40 + 38 * i);
  });
  menuTexture.needsUpdate = true;
}

function placeMenu(frame, source, space) {
  const grip = frame.getPose(source.gripSpace ?? source.targetRaySpace, space);
  if (!grip) return;
  menu.matrixAutoUpdate = false;
  menu.matrix.fromArray(grip.transform.matrix)
    .multiply(new THREE.Matrix4().makeTranslation(-0.12, 0.08, -0.02));
}

// ---------------------------------------------------------------- the XR session
function onFrame(time, frame) {
  if (frame) {
    state.frames += 1;
    const space = renderer.xr.getReferenceSpace();
    const source = primary(frame.session);
    const pose = source && frame.getPose(source.gripSpace ?? source.targetRaySpace, space);
    if (pose) {
      const buttons = buttonsOf(source.gamepad);
      send(pose, buttons, source.gamepad.buttons[GRIP].value > PRESSED);
      if (state.menu.open) placeMenu(frame, source, space);
    }
  }
  renderer.render(scene, camera);
}

async function enter() {
  const xr = navigator.xr;
  if (!xr) { ui.status.textContent = 'this browser has no WebXR'; return; }
  const mode = (await xr.isSessionSupported('immersive-ar')) ? 'immersive-ar'
    : (await xr.isSessionSupported('immersive-vr')) ? 'immersive-vr' : null;
  if (!mode) { ui.status.textContent = 'no immersive session on this device'; return; }
  const session = await xr.requestSession(mode, {optionalFeatures: ['local-floor']});
  scene.background = mode === 'immersive-vr' ? new THREE.Color(0x30343a) : null;
  renderer.setAnimationLoop(onFrame);  // before setSession: one loop, driven by XR frames
  await renderer.xr.setSession(session);
  state.session = mode;
  ui.status.textContent = `in ${mode}`;
  session.addEventListener('end', () => {
    state.session = null;
    ui.status.textContent = 'paired: the twin is live';
  });
}

ui.enter.addEventListener('click', () => enter().catch((err) => {
  ui.status.textContent = `cannot enter XR: ${err.message}`;
}));
renderer.setAnimationLoop(onFrame);
connect();
