// ecove's live view: frames from the compositor over a WebSocket, views back (docs/web.md).
'use strict';

const $ = (id) => document.getElementById(id);
const canvas = $('frame');
const ctx2d = canvas.getContext('2d');
const token = new URLSearchParams(location.search).get('token');

// What the page has seen, for people and for the tests (tests/web).
const state = window.ecove = {
  viewer: 0, camera: 'shared', connected: false, closed: null, errors: [],
  frames: 0, lastFrame: -1, frameLog: [], events: [], ring: null, latencies: [], transit: [], inPage: [], toPage: [],
  view: { yaw: 0, pitch: 20, distance: 3.09 }, home: { yaw: 0, pitch: 20, distance: 3.09 }, // until the hello says
  limits: { pitch: 89, min_distance: 0.5, max_distance: 100 }, palette: [], progress: [],
};
let input = 0;                 // number of our last input
const inputAt = new Map();     // input number -> performance.now() when it was made
let waitingFor = 0;            // the first input whose picture has not arrived
let dragging = null;
const arrivals = [];           // performance.now() of recent frames, for frames per second

const url = `${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/ws${token ? '?token=' + encodeURIComponent(token) : ''}`;
const ws = new WebSocket(url);
ws.binaryType = 'arraybuffer';

function status(text, bad) {
  $('status').textContent = text;
  $('status').className = bad ? 'bad' : '';
}

ws.onopen = () => { state.connected = true; status('connected'); };
ws.onclose = (e) => {
  state.connected = false;
  state.closed = { code: e.code, reason: e.reason };
  status(`disconnected${e.reason ? ': ' + e.reason : ''} (${e.code})`, true);
};
// In arrival order: a frame's image decodes asynchronously, the next message waits for it.
let pending = Promise.resolve();
ws.onmessage = (e) => {
  const arrived = Date.now();
  pending = pending.then(() => (typeof e.data === 'string' ? onText(JSON.parse(e.data)) : onFrame(e.data, arrived)))
    .catch((err) => { state.errors.push(String(err)); status('page error: ' + err, true); });
};

function onText(m) {
  if (m.type === 'hello') {
    state.viewer = m.viewer;
    state.camera = m.camera;
    state.home = m.home;
    state.limits = m.limits;
    state.palette = m.palette;
    state.view = { ...m.home };
    $('image').value = m.image;
    $('camera-mode').textContent = m.camera === 'shared'
      ? `shared camera: everyone sees the same view, whoever drags moves it (you are viewer ${m.viewer})`
      : `own camera: your views are rendered in turn with the other viewers' (you are viewer ${m.viewer})`;
    if (m.ring) showRing(m.ring);
    m.events.forEach(showEvent);
    showProgress(m.progress);
    if (m.camera === 'own') sendView(); // own mode: the cluster renders for us once it has our camera
  } else if (m.type === 'ring') {
    showRing(m.ring);
  } else if (m.type === 'event') {
    showEvent(m.event);
  } else if (m.type === 'progress') {
    showProgress(m.progress);
  } else if (m.type === 'error') {
    state.errors.push(m.message);
    waitingFor = 0; // a refused view is never rendered
    inputAt.clear();
    status('the cluster refused: ' + m.message, true);
  }
}

// A stage before the first frame (loading, partitioning, mask proxies), in the status line
// until a frame is drawn.
function showProgress(p) {
  if (!p) return;
  state.progress.push(p);
  if (state.progress.length > 200) state.progress.splice(0, 100);
  if (state.frames > 0) return;
  status(`preparing the scene: ${p.node}: ${p.stage} ${Math.floor(100 * p.done)}% (${p.elapsed_s.toFixed(1)} s)`);
}

let statsShown = 0;
async function onFrame(buf, arrived) {
  try {
    await drawFrame(buf, arrived);
  } finally {
    if (ws.readyState === WebSocket.OPEN) ws.send('{"type":"ack"}'); // room for the next frame, drawn or not
  }
}

async function drawFrame(buf, arrived) {
  const n = new DataView(buf).getUint32(0, true);
  const info = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
  const blob = new Blob([new Uint8Array(buf, 4 + n)], { type: 'image/' + info.image });
  const bitmap = await createImageBitmap(blob);
  if (canvas.width !== bitmap.width || canvas.height !== bitmap.height) {
    canvas.width = bitmap.width;
    canvas.height = bitmap.height;
  }
  ctx2d.drawImage(bitmap, 0, 0);
  bitmap.close();
  const now = performance.now();
  // Composited to drawn (encode, send, decode): both clocks are wall clocks, the same host's
  // when the page runs beside the compositor (else they differ by the hosts' offset).
  if (info.written_wall_ns) state.transit.push(Date.now() - info.written_wall_ns / 1e6);
  state.inPage.push(Date.now() - arrived); // arrival to drawn: decoding and drawing
  if (info.encoded_wall_ns) state.toPage.push(arrived - info.encoded_wall_ns / 1e6); // encoded to arrived
  for (const list of [state.transit, state.inPage, state.toPage]) if (list.length > 2000) list.splice(0, 1000);
  state.frames++;
  if (state.frames === 1 && state.progress.length && state.connected) status('connected');
  state.lastFrame = info.frame;
  state.lastInfo = info;
  state.frameLog.push({ frame: info.frame, at: now, wall: Date.now(), bytes: info.image_bytes, viewer: info.view.viewer, input: info.view.input });
  if (state.frameLog.length > 2000) state.frameLog.splice(0, 1000);
  arrivals.push(now);
  while (arrivals.length > 1 && now - arrivals[0] > 2000) arrivals.shift();
  // Input to picture: the first frame whose view reflects our input (or a later one of ours).
  if (waitingFor && info.view.viewer === state.viewer && info.view.input >= waitingFor) {
    state.latencies.push(now - inputAt.get(waitingFor));
    $('s-input').textContent = (now - inputAt.get(waitingFor)).toFixed(0);
    for (const k of inputAt.keys()) if (k <= info.view.input) inputAt.delete(k);
    waitingFor = 0;
  } else if (waitingFor && now - inputAt.get(waitingFor) > 2000) {
    // Shared camera: another viewer moved it before our view was rendered; ours never will be.
    waitingFor = 0;
    inputAt.clear();
  }
  // Shared camera: follow what is shown unless we are the one moving it (an input queued by
  // sendView and not yet sent counts: a frame arriving in between took back a wheel's zoom).
  if (state.camera === 'shared' && !dragging && !waitingFor && !sendQueued) state.view = { yaw: info.view.yaw, pitch: info.view.pitch, distance: info.view.distance };
  if (now - statsShown > 200) { // five times a second: the panel's layout is not worth a frame
    statsShown = now;
    showStats(info);
  }
}

const fmt = (x, d = 1) => (x === null || x === undefined ? '-' : Number(x).toFixed(d));

function showStats(info) {
  const t = info.timings_ms || {};
  $('s-frame').textContent = info.frame;
  $('s-fps').textContent = arrivals.length > 1 ? fmt(1000 * (arrivals.length - 1) / (arrivals[arrivals.length - 1] - arrivals[0])) : '-';
  $('s-rt').textContent = fmt(t.RT_max);
  $('s-clt').textContent = fmt(t.CLT_max, 2);
  $('s-cmp').textContent = fmt(t.CMP, 2);
  $('s-latency').textContent = fmt(t.latency);
  $('s-encode').textContent = fmt(info.encode_ms, 2);
  $('s-bytes').textContent = info.image_bytes;
  $('s-view').textContent = `${fmt(info.view.yaw)}°, ${fmt(info.view.pitch)}°, ${fmt(info.view.distance, 2)}`;
  if (info.sent_bytes_by_peer && state.ring) {
    const rows = $('ring').tBodies[0].rows;
    info.sent_bytes_by_peer.forEach((b, p) => { if (rows[p]) rows[p].cells[5].textContent = fmt(b / 1e6, 1); });
  }
}

function showRing(ring) {
  state.ring = ring;
  const body = $('ring').tBodies[0];
  body.innerHTML = '';
  for (const n of ring.nodes) {
    const tr = body.insertRow();
    const colour = state.palette.length ? '#' + state.palette[n.peer % state.palette.length].toString(16).padStart(6, '0') : '#888';
    const faces = n.own_faces + (n.buddy_faces ? ` + ${n.buddy_faces}` : '');
    [`<span class="swatch" style="background:${colour}"></span>${n.name}`, n.buddy, n.fragments, faces,
      fmt(n.bytes.total / 1e6, 1), '-'].forEach((v) => { tr.insertCell().innerHTML = v; });
    tr.title = `owns ${n.own_faces} faces, holds its buddy's ${n.buddy_faces} and ${n.mask_triangles} mask triangles (${fmt(100 * n.share_of_whole_mesh, 0)}% of the whole mesh's bytes)`;
  }
}

function showEvent(e) {
  state.events.push(e);
  const li = document.createElement('li');
  li.className = e.event;
  const when = e.wall_ns ? new Date(e.wall_ns / 1e6).toLocaleTimeString() : '';
  const what = e.event === 'lost' ? `lost ${e.agent} (${e.how}); ${e.agents_left} agents from frame ${e.from_frame}`
    : e.event === 'joined' ? `${e.agent} joined${e.configured ? '' : ' (new)'} at frame ${e.from_frame}`
    : e.event === 'rebalanced' ? `rebalanced (CAMP) from frame ${e.from_frame}${e.fragments_moved !== undefined ? ', ' + e.fragments_moved + ' fragments moved' : ''}`
    : JSON.stringify(e);
  li.textContent = `${when} ${what}`;
  $('events').prepend(li);
}

// Input: every change of the camera is one numbered view; the server keeps only the latest.
let sendQueued = false;
function sendView() {
  if (sendQueued) return;
  sendQueued = true;
  setTimeout(() => { // pointer events of one task become one view
    sendQueued = false;
    if (ws.readyState !== WebSocket.OPEN) return;
    input++;
    inputAt.set(input, performance.now());
    if (!waitingFor) waitingFor = input;
    ws.send(JSON.stringify({ type: 'view', ...state.view, input }));
  }, 0);
}

canvas.addEventListener('pointerdown', (e) => {
  dragging = { x: e.clientX, y: e.clientY };
  canvas.classList.add('dragging');
  canvas.setPointerCapture(e.pointerId);
});
canvas.addEventListener('pointermove', (e) => {
  if (!dragging) return;
  const v = state.view;
  v.yaw = (v.yaw - 0.4 * (e.clientX - dragging.x)) % 360;
  v.pitch = Math.max(-state.limits.pitch, Math.min(state.limits.pitch, v.pitch + 0.4 * (e.clientY - dragging.y)));
  dragging = { x: e.clientX, y: e.clientY };
  sendView();
});
const endDrag = () => { dragging = null; canvas.classList.remove('dragging'); };
canvas.addEventListener('pointerup', endDrag);
canvas.addEventListener('pointercancel', endDrag);
canvas.addEventListener('wheel', (e) => {
  e.preventDefault();
  const v = state.view;
  v.distance = Math.max(state.limits.min_distance, Math.min(state.limits.max_distance, v.distance * Math.exp(0.001 * e.deltaY)));
  sendView();
}, { passive: false });
window.addEventListener('keydown', (e) => {
  if (e.key === 'r' || e.key === 'R' || e.key === 'Home') {
    state.view = { ...state.home };
    sendView();
  }
});
$('owners').addEventListener('change', (e) => ws.send(JSON.stringify({ type: 'options', owners: e.target.checked })));
$('image').addEventListener('change', (e) => ws.send(JSON.stringify({ type: 'options', image: e.target.value })));
