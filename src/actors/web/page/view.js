// ecove's live view: frames from the compositor over a WebSocket, views back (docs/web.md).
'use strict';

const $ = (id) => document.getElementById(id);
const stage = $('stage');
const canvas = $('frame');
const ctx2d = canvas.getContext('2d');
const token = new URLSearchParams(location.search).get('token');

// What the page has seen, for people and for the tests (tests/web).
const state = window.ecove = {
  viewer: 0, camera: 'shared', connected: false, closed: null, errors: [],
  frames: 0, lastFrame: -1, frameLog: [], events: [], ring: null, latencies: [], transit: [], inPage: [], toPage: [],
  view: { yaw: 0, pitch: 20, distance: 3.09 }, home: { yaw: 0, pitch: 20, distance: 3.09 }, // until the hello says
  limits: { pitch: 89, min_distance: 0.5, max_distance: 100 }, palette: [], progress: [],
  scene: null, background: '#303030', finished: null, // what is rendered; how the run ended (null: it goes on)
  connects: 0, retries: 0, reconnecting: false,       // opened sockets; tries since the last open
  statusLog: [], setupSeen: [], panel: true, fit: null,
};
let input = 0;                 // number of our last input
const inputAt = new Map();     // input number -> performance.now() when it was made
let waitingFor = 0;            // the first input whose picture has not arrived
let dragging = null;
const arrivals = [];           // performance.now() of recent frames, for frames per second

const url = `${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/ws${token ? '?token=' + encodeURIComponent(token) : ''}`;
let ws = null;
let retryTimer = null;

// kind: '' (plain), 'bad' or 'done'.
function status(text, kind = '') {
  $('status').textContent = text;
  $('status').className = kind;
  state.statusLog.push({ text, kind, frames: state.frames, at: Date.now() });
  if (state.statusLog.length > 400) state.statusLog.splice(0, 200);
}

// -- the canvas fills what the panel leaves, keeping the frame's shape ------------------------

function fit() {
  const W = stage.clientWidth, H = stage.clientHeight;
  if (!W || !H || !canvas.width || !canvas.height) return;
  const s = Math.min(W / canvas.width, H / canvas.height);
  const w = Math.max(1, Math.floor(canvas.width * s)), h = Math.max(1, Math.floor(canvas.height * s));
  canvas.style.width = w + 'px';
  canvas.style.height = h + 'px';
  state.fit = { area: [W, H], canvas: [w, h] };
}
new ResizeObserver(fit).observe(stage);

function setPanel(open) {
  state.panel = open;
  document.body.classList.toggle('collapsed', !open);
  $('panel-toggle').setAttribute('aria-expanded', String(open));
  $('panel-toggle').textContent = open ? 'hide panel' : 'panel';
  fit();
}
$('panel-toggle').addEventListener('click', () => setPanel(!state.panel));
setPanel(window.innerWidth >= 800); // a phone-sized window starts with the canvas alone

function paintBackground() {
  ctx2d.fillStyle = state.background;
  ctx2d.fillRect(0, 0, canvas.width, canvas.height);
}
paintBackground();

// -- the connection, and again after a loss ---------------------------------------------------

function connect() {
  retryTimer = null;
  const sock = new WebSocket(url);
  ws = sock;
  sock.binaryType = 'arraybuffer';
  sock.onopen = () => {
    if (sock !== ws) return;
    state.connected = true;
    state.connects++;
    state.retries = 0;
    state.reconnecting = false;
    canvas.classList.remove('stale');
    status(state.frames ? (state.connects > 1 ? 'reconnected' : 'connected') : 'connected: setting up');
  };
  sock.onclose = (e) => onClose(sock, e);
  // In arrival order: a frame's image decodes asynchronously, the next message waits for it.
  let pending = Promise.resolve();
  sock.onmessage = (e) => {
    const arrived = Date.now();
    pending = pending.then(() => (typeof e.data === 'string' ? onText(JSON.parse(e.data)) : onFrame(sock, e.data, arrived)))
      .catch((err) => { state.errors.push(String(err)); status('page error: ' + err, 'bad'); });
  };
}

function onClose(sock, e) {
  if (sock !== ws) return;
  state.connected = false;
  state.closed = { code: e.code, reason: e.reason };
  canvas.classList.toggle('stale', !state.finished && e.code !== 1000);
  arrivals.length = 0;
  $('s-fps').textContent = '-';
  // 1000 is sent only after "finished" (web_view::finish).
  if (state.finished || e.code === 1000) return showFinished(state.finished);
  // Anything else: the compositor's node went away or the network did; try again, more slowly.
  const delay = [1, 2, 4][state.retries] || 5;
  state.retries++;
  state.reconnecting = true;
  const what = state.connects === 0 ? 'Cannot reach the cluster'
    : e.code === 1006 ? 'Connection to the cluster lost'
    : `Connection to the cluster lost: ${e.reason || 'closed'} (${e.code})`;
  let left = delay;
  const tick = () => {
    if (left <= 0) {
      status(`${what}; reconnecting… (try ${state.retries})`, 'bad');
      connect();
      return;
    }
    status(`${what}; reconnecting in ${left} s`, 'bad');
    left--;
    retryTimer = setTimeout(tick, 1000);
  };
  tick();
  showSetup();
}

function finishedText(f) {
  if (!f) return 'Run finished';
  const n = f.frames;
  if (f.stopped_by && f.frames_asked && n < f.frames_asked) return `Run stopped by ${f.stopped_by} after ${n} of ${f.frames_asked} frames`;
  return `Run finished (${n} frame${n === 1 ? '' : 's'})`;
}

function showFinished(f) {
  state.reconnecting = false;
  if (retryTimer) clearTimeout(retryTimer);
  retryTimer = null;
  arrivals.length = 0;
  $('s-fps').textContent = '-';
  status(finishedText(f), 'done');
  showSetup();
  showScene();
}

function onText(m) {
  if (m.type === 'hello') {
    const first = !state.scene;
    state.viewer = m.viewer;
    state.camera = m.camera;
    state.home = m.home;
    state.limits = m.limits;
    state.palette = m.palette;
    state.scene = m.scene || {};
    if (m.background) {
      state.background = m.background;
      stage.style.background = canvas.style.background = m.background;
    }
    if (first) state.view = { ...m.home }; // after a reconnection: the camera we had
    if (!state.frames && state.scene.width > 0 && state.scene.height > 0) { // the frame's shape before it comes
      canvas.width = state.scene.width;
      canvas.height = state.scene.height;
      paintBackground();
      fit();
    }
    if (first) $('image').value = m.image;
    else sendOptions({ image: $('image').value, owners: $('owners').checked }); // a new viewer to the server
    $('camera-mode').textContent = m.camera === 'shared'
      ? `shared camera: everyone sees the same view, whoever drags moves it (you are viewer ${m.viewer})`
      : `own camera: your views are rendered in turn with the other viewers' (you are viewer ${m.viewer})`;
    state.events = [];
    $('events').innerHTML = '';
    if (m.ring) showRing(m.ring);
    m.events.forEach(showEvent);
    showProgress(m.progress);
    showScene();
    if (m.finished) onFinished(m.finished);
    else if (m.camera === 'own') sendView(); // own mode: the cluster renders for us once it has our camera
  } else if (m.type === 'ring') {
    showRing(m.ring);
  } else if (m.type === 'event') {
    showEvent(m.event);
  } else if (m.type === 'progress') {
    showProgress(m.progress);
  } else if (m.type === 'finished') {
    onFinished(m.finished);
  } else if (m.type === 'error') {
    state.errors.push(m.message);
    waitingFor = 0; // a refused view is never rendered
    inputAt.clear();
    status('the cluster refused: ' + m.message, 'bad');
  }
}

function onFinished(f) {
  state.finished = f || {};
  showFinished(state.finished);
}

// -- before the first frame: the setup's stages over the canvas -------------------------------

function plainStage(s) {
  let m;
  if (s === 'load') return 'Reading the mesh';
  if ((m = /^partition: (.*)$/.exec(s))) return `Cutting the mesh into pieces (${m[1]})`;
  if (s === 'normals and closure') return 'Working out the normals, and whether the mesh is closed';
  if ((m = /^mask proxies of (\d+) owner sets?$/.exec(s))) return `Building the masks: simplified copies of the other agents' parts (${m[1]} parts)`;
  if ((m = /^scene parts to (\d+) agents?, and their setup$/.exec(s))) return `Sending the parts to ${m[1]} agents, who get ready to draw`;
  return s;
}

const stagesDone = [];  // [stage, seconds] of the stages that ended, in order
let lastProgress = null;

function showProgress(p) {
  if (!p) return;
  state.progress.push(p);
  if (state.progress.length > 200) state.progress.splice(0, 100);
  const key = p.node + ': ' + p.stage;
  if (lastProgress && lastProgress.key !== key && !stagesDone.some((d) => d.key === lastProgress.key)) stagesDone.push(lastProgress);
  lastProgress = { key, stage: p.stage, node: p.node, done: p.done, elapsed_s: p.elapsed_s };
  if (p.done >= 1 && !stagesDone.some((d) => d.key === key)) stagesDone.push(lastProgress);
  showSetup();
}

// Shown until the first frame is drawn, unless the run has ended.
function showSetup() {
  const visible = state.frames === 0 && !state.finished;
  $('setup').hidden = !visible;
  if (!visible) return;
  const p = lastProgress;
  $('setup-title').textContent = state.reconnecting ? 'Waiting for the cluster' : 'Setting up the scene';
  if (!state.connected && !state.connects) {
    $('setup-stage').textContent = 'Connecting to the cluster…';
  } else if (!p) {
    $('setup-stage').textContent = 'Waiting for the cluster to report its first stage…';
  } else {
    const finished = p.done >= 1;
    $('setup-stage').textContent = plainStage(p.stage) + (finished ? ': done' : '');
    $('setup-stage').title = p.stage;
    $('setup-bar').style.width = `${Math.round(100 * Math.min(1, Math.max(0, p.done)))}%`;
    $('setup-detail').textContent = `${p.node}: ${Math.floor(100 * p.done)}% after ${Number(p.elapsed_s).toFixed(1)} s`
      + (finished ? '; waiting for the next stage' : '');
  }
  const list = $('setup-done');
  list.innerHTML = '';
  for (const d of stagesDone) {
    if (p && d.key === p.key) continue;
    const li = document.createElement('li');
    li.textContent = `✓ ${plainStage(d.stage)} (${Number(d.elapsed_s).toFixed(1)} s)`;
    li.title = `${d.node}: ${d.stage}`;
    list.appendChild(li);
  }
  state.setupSeen.push({ text: $('setup-stage').textContent, at: Date.now(), connected: state.connected });
  if (state.setupSeen.length > 200) state.setupSeen.splice(0, 100);
}
showSetup();

// -- frames ------------------------------------------------------------------------------------

let statsShown = 0;
async function onFrame(sock, buf, arrived) {
  try {
    await drawFrame(buf, arrived);
  } finally {
    if (sock.readyState === WebSocket.OPEN) sock.send('{"type":"ack"}'); // room for the next frame, drawn or not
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
    fit();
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
  if (state.frames === 1) {
    showSetup(); // hidden from now on
    if (state.connected && !state.finished) status(state.connects > 1 ? 'reconnected' : 'connected');
  }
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
const count = (x) => (typeof x === 'number' ? x.toLocaleString('en-US') : '-');

function showStats(info) {
  const t = info.timings_ms || {};
  $('s-frame').textContent = info.frame;
  $('s-fps').textContent = !state.finished && arrivals.length > 1 ? fmt(1000 * (arrivals.length - 1) / (arrivals[arrivals.length - 1] - arrivals[0])) : '-';
  $('s-rt').textContent = fmt(t.RT_max);
  $('s-clt').textContent = fmt(t.CLT_max, 2);
  $('s-cmp').textContent = fmt(t.CMP, 2);
  $('s-latency').textContent = fmt(t.latency);
  $('s-encode').textContent = fmt(info.encode_ms, 2);
  $('s-bytes').textContent = count(info.image_bytes);
  $('s-view').textContent = `${fmt(info.view.yaw)}°, ${fmt(info.view.pitch)}°, ${fmt(info.view.distance, 2)}`;
  if (info.sent_bytes_by_peer && state.ring) {
    const rows = $('ring').tBodies[0].rows;
    info.sent_bytes_by_peer.forEach((b, p) => { if (rows[p]) rows[p].cells[4].textContent = fmt(b / 1e6, 1); });
  }
  showScene();
}

// What is rendered: the hello's scene, the ring's mesh and faces once it is planned.
function showScene() {
  const s = state.scene || {}, r = state.ring;
  $('i-mesh').textContent = (r && r.mesh) || s.mesh || '-';
  $('i-faces').textContent = r && typeof r.faces === 'number' ? count(r.faces) : 'not counted yet';
  const w = (state.lastInfo && state.lastInfo.width) || s.width, h = (state.lastInfo && state.lastInfo.height) || s.height;
  $('i-resolution').textContent = w && h ? `${w} × ${h}` : '-';
  const ringAgents = r && r.nodes ? r.nodes.length : null;
  $('i-agents').textContent = ringAgents === null ? (s.agents === undefined ? '-' : `${s.agents} configured`)
    : ringAgents === s.agents || s.agents === undefined ? String(ringAgents) : `${ringAgents} (of ${s.agents} configured)`;
  const asked = s.frames;
  const done = state.finished ? state.finished.frames : state.lastInfo ? state.lastInfo.frame + 1 : 0;
  $('i-frames').textContent = asked === undefined ? '-' : asked === 0 ? `until stopped (${count(done)} so far)` : `${count(done)} of ${count(asked)}`;
}

function showRing(ring) {
  state.ring = ring;
  const body = $('ring').tBodies[0];
  body.innerHTML = '';
  for (const n of ring.nodes) {
    const tr = body.insertRow();
    const colour = state.palette.length ? '#' + state.palette[n.peer % state.palette.length].toString(16).padStart(6, '0') : '#888';
    const swatch = document.createElement('span');
    swatch.className = 'swatch';
    swatch.style.background = colour;
    tr.insertCell().append(swatch, n.name);
    [n.buddy, count(n.own_faces), fmt(n.bytes.total / 1e6, 1), '-'].forEach((v) => { tr.insertCell().textContent = v; });
    tr.title = `${n.name} owns ${count(n.own_faces)} faces in ${count(n.fragments)} pieces (fragments), keeps a copy of its buddy's `
      + `${count(n.buddy_faces)} faces and ${count(n.mask_triangles)} mask triangles (${fmt(100 * n.share_of_whole_mesh, 0)}% of the whole mesh's bytes)`;
  }
  showScene();
}

// -- membership events in plain words; the raw record in the tooltip --------------------------

// For reasons given in CAF's terms alone (exit_in_words in src/actors/exit_words.hpp gives words).
const reasons = [
  [/remote_link_unreachable/, "its node's connection dropped"],
  [/declared dead/, 'it stopped answering'],
  [/gossip: left/, 'it left the cluster'],
  [/did not reconnect/, 'it did not come back after the takeover'],
  [/user_shutdown/, 'it was shut down'],
  [/exit_reason\(kill\)/, 'it was killed'],
  [/exit_reason\(normal\)/, 'it ended'],
  [/unhandled_exception|runtime_error/, 'it failed with an error'],
  [/out_of_workers/, 'it ran out of worker threads'],
  [/exit_reason\(unreachable\)/, 'its node stopped answering'],
  [/connection lost/, 'its connection dropped'],
];

function plainHow(how) {
  const h = String(how || '');
  const words = /(?:^|: )([^:[]+?) \[[^\]]+\]$/.exec(h); // "...: its node's connection dropped [exit_reason(...)]"
  const hit = words ? [null, words[1]] : reasons.find(([re]) => re.test(h));
  let m, by = '';
  if ((m = /buddy monitor on ([^:]+):/.exec(h))) by = `${m[1]}, its buddy, noticed`;
  else if (/seen by the data server/.test(h)) by = 'the data server noticed';
  else if (/^gossip/.test(h)) by = 'the other nodes noticed';
  const raw = h.replace(/^seen by (the data server|its buddy monitor on [^:]+): /, '');
  return (hit ? hit[1] : raw || 'no reason given') + (by ? ` (${by})` : '');
}

function describeEvent(e) {
  const from = e.from_frame !== undefined ? ` from frame ${e.from_frame}` : '';
  switch (e.event) {
    case 'lost': return `${e.agent} lost: ${plainHow(e.how)}; ${e.agents_left} agent${e.agents_left === 1 ? '' : 's'}${from}`;
    case 'joined': return `${e.agent} joined${e.configured === false ? ' (not in the config)' : ''}${e.from_frame !== undefined ? ' at frame ' + e.from_frame : ''}`;
    case 'rebalanced': return `work shared out again${from}${e.fragments_moved !== undefined ? ', ' + e.fragments_moved + ' pieces moved' : ''}`;
    case 'compositor_lost': return `compositor ${e.compositor} lost: ${plainHow(e.how)}; ${e.by} puts the images together${from}`;
    case 'data_server_lost': return `data server ${e.data_server} lost: ${plainHow(e.how)}; ${e.by} took over${from}`;
    default: return JSON.stringify(e);
  }
}

function showEvent(e) {
  state.events.push(e);
  const li = document.createElement('li');
  li.className = e.event;
  const when = e.wall_ns ? new Date(e.wall_ns / 1e6).toLocaleTimeString() : '';
  li.textContent = `${when} ${describeEvent(e)}`;
  li.title = (e.event === 'rebalanced' ? 'CAMP rebalancing: ' : '') + (e.how ? e.how + '\n' : '') + JSON.stringify(e);
  $('events').prepend(li);
}

// -- input: every change of the camera is one numbered view; the server keeps only the latest --

let sendQueued = false;
function sendView() {
  if (sendQueued) return;
  sendQueued = true;
  setTimeout(() => { // pointer events of one task become one view
    sendQueued = false;
    if (!ws || ws.readyState !== WebSocket.OPEN) return;
    input++;
    inputAt.set(input, performance.now());
    if (!waitingFor) waitingFor = input;
    ws.send(JSON.stringify({ type: 'view', ...state.view, input }));
  }, 0);
}

function sendOptions(o) {
  if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify({ type: 'options', ...o }));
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
  if (e.target instanceof HTMLSelectElement) return; // its own keys pick an option
  if (e.key === 'r' || e.key === 'R' || e.key === 'Home') {
    state.view = { ...state.home };
    sendView();
  } else if (e.key === 'p' || e.key === 'P') {
    setPanel(!state.panel);
  }
});
$('owners').addEventListener('change', (e) => sendOptions({ owners: e.target.checked }));
$('image').addEventListener('change', (e) => sendOptions({ image: e.target.value }));

connect();
