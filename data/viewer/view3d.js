// The 3D view of the page `sabiom demo` writes (apps/sabiom/cmd_demo.cpp puts this file into
// index.html as a module script). three.js comes from viewer/three-src.js (window.SABIOM_JS: the
// sources as strings) and the face from viewer/face-glb.js (window.SABIOM_GLB: the .glb in
// base64), both classic scripts, and the modules are imported from blob URLs: browsers refuse
// module files and fetch() from file:// pages, and this works from a static server too.
//
// The page holds #view3d-status (messages), #view3d-canvas, #view3d-controls (filled here) and
// #view3d-config: JSON {"jaw": {target: jaw opening per unit weight}} that drives the lower
// teeth's "jaw" target from the face's weights.
//
// Test hook: a URL hash "#morph=NAME:W,NAME:W&clip=NAME:T" sets those sliders (and the clip's
// time) through the same input events a user's drag fires. When the first frame is drawn, one
// line "sabiom_view: {json}" is logged with the targets, clips, whether WebGL is on and the
// weights; without WebGL the line comes without a frame.

const statusBox = document.getElementById('view3d-status');
const config = JSON.parse(document.getElementById('view3d-config').textContent);

function say(text) {
  statusBox.textContent = text;
}

function blobUrl(text) {
  return URL.createObjectURL(new Blob([text], { type: 'text/javascript' }));
}

// The modules from blob URLs, each import of 'three' (and GLTFLoader's of its utilities)
// pointed at the blob of that module: blob URLs have no folder to resolve names against.
async function loadThree() {
  const src = window.SABIOM_JS;
  const three = blobUrl(src.three);
  const fromThree = (t) => t.replaceAll("from 'three'", `from '${three}'`);
  const bgu = blobUrl(fromThree(src.bgu));
  const gltf = blobUrl(fromThree(src.gltf).replaceAll(
    "from '../utils/BufferGeometryUtils.js'", `from '${bgu}'`));
  const orbit = blobUrl(fromThree(src.orbit));
  const [THREE, loader, controls] = await Promise.all([import(three), import(gltf), import(orbit)]);
  return { THREE, GLTFLoader: loader.GLTFLoader, OrbitControls: controls.OrbitControls };
}

function glbBuffer() {
  const bin = atob(window.SABIOM_GLB);
  const bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; ++i) bytes[i] = bin.charCodeAt(i);
  return bytes.buffer;
}

function parseGlb(GLTFLoader, buffer) {
  return new Promise((resolve, reject) => new GLTFLoader().parse(buffer, '', resolve, reject));
}

// Probed on a canvas of its own: three.js reports a failed context as a console error.
function hasWebgl() {
  try {
    return !!document.createElement('canvas').getContext('webgl2');
  } catch (e) {
    return false;
  }
}

// The face (the mesh with the most morph targets), its target names in index order, their
// groups (from the .glb's targetKinds) and the lower teeth.
function describe(gltf) {
  let face = null;
  let teeth = null;
  gltf.scene.traverse((o) => {
    if (!o.isMesh) return;
    const n = o.morphTargetInfluences ? o.morphTargetInfluences.length : 0;
    if (n > 0 && (!face || n > face.morphTargetInfluences.length) && !o.name.startsWith('teeth'))
      face = o;
    if (o.name.startsWith('teeth_lower') && o.morphTargetInfluences) teeth = o;
  });
  const dict = face ? face.morphTargetDictionary : {};
  const names = Object.keys(dict).sort((a, b) => dict[a] - dict[b]);
  const kinds = (face && face.userData.targetKinds) || {};
  const aliases = (face && face.userData.aliases) || {};
  const groupOf = { expression: 'Expressions', muscle: 'Muscles', group: 'Muscles',
                    arkit: 'ARKit shapes', alias: 'ARKit shapes' };
  const groups = {};
  for (const n of names) (groups[groupOf[kinds[n]] || 'Other'] ||= []).push(n);
  const clips = gltf.animations.map((c) => ({ name: c.name, duration: c.duration }));
  return { face, teeth, names, aliases, groups, clips };
}

function hashRequests() {
  const out = { morph: [], clip: null };
  for (const part of decodeURIComponent(location.hash.slice(1)).split('&')) {
    const [key, value] = part.split('=');
    if (!value) continue;
    const pairs = value.split(',').map((p) => {
      const i = p.lastIndexOf(':');
      return [p.slice(0, i), Number(p.slice(i + 1))];
    });
    if (key === 'morph') out.morph.push(...pairs);
    if (key === 'clip') out.clip = pairs[0];
  }
  return out;
}

function element(tag, props = {}, children = []) {
  const e = Object.assign(document.createElement(tag), props);
  for (const c of children) e.append(c);
  return e;
}

// The scene: the face and teeth, lights that move with the camera so that any side is shaded,
// and a camera framing the face from the front.
function makeScene(THREE, gltf, canvas) {
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setSize(canvas.width, canvas.height, false);
  renderer.setClearColor(0x30343b, 1);
  const scene = new THREE.Scene();
  scene.add(gltf.scene);
  const box = new THREE.Box3().setFromObject(gltf.scene);
  const size = box.getSize(new THREE.Vector3());
  const centre = box.getCenter(new THREE.Vector3());
  const camera = new THREE.PerspectiveCamera(30, canvas.width / canvas.height, 0.01, 10);
  const fit = Math.max(size.y, size.x / camera.aspect) * 0.5;
  camera.position.set(centre.x, centre.y, centre.z + fit / Math.tan(THREE.MathUtils.degToRad(15)));
  camera.lookAt(centre);
  scene.add(camera);
  camera.add(new THREE.HemisphereLight(0xffffff, 0x444444, 0.7));
  const key = new THREE.DirectionalLight(0xffffff, 2.2);
  key.position.set(-0.5, 0.6, 0.8);
  const fill = new THREE.DirectionalLight(0xffffff, 0.6);
  fill.position.set(0.7, -0.1, 0.6);
  camera.add(key, fill);
  return { renderer, scene, camera, centre };
}

function sliderRow(name, onInput) {
  const input = element('input', { type: 'range', min: 0, max: 1, step: 0.01, value: 0 });
  const shown = element('output', { value: '0.00' });
  input.addEventListener('input', () => onInput(Number(input.value)));
  return { input, shown, row: element('label', { className: 'view3d-slider' },
                                      [element('span', { textContent: name }), input, shown]) };
}

// The controls: the clip player, the reset button and one slider per morph target, grouped.
function makeControls(view, info) {
  const box = document.getElementById('view3d-controls');
  const select = element('select', {}, info.clips.map((c, k) =>
    element('option', { value: String(k), textContent: c.name })));
  const play = element('button', { type: 'button', textContent: 'Play' });
  const time = element('input', { type: 'range', min: 0, max: 1, step: 0.01, value: 0 });
  const clock = element('output', { value: '0.00 s' });
  const reset = element('button', { type: 'button', textContent: 'Reset' });
  select.addEventListener('change', () => view.selectClip(Number(select.value)));
  play.addEventListener('click', () => view.togglePlay());
  time.addEventListener('input', () => view.scrub(Number(time.value)));
  reset.addEventListener('click', () => view.reset());
  box.append(element('div', { className: 'view3d-player' },
                     [element('span', { textContent: 'clip ' }), select, play, time, clock, reset]));
  const sliders = {};
  for (const [group, names] of Object.entries(info.groups)) {
    const rows = names.map((n) => {
      const s = sliderRow(n, (w) => view.setWeight(n, w));
      sliders[n] = s;
      return s.row;
    });
    box.append(element('details', { open: group === 'Expressions' },
                       [element('summary', { textContent: `${group} (${names.length})` }), ...rows]));
  }
  return { select, play, time, clock, sliders };
}

// The view's state: the sliders' weights, or the selected clip at its time when the clip is
// active (played or scrubbed); moving a slider stops the clip where it is.
class View {
  constructor(lib, gltf, info, canvas) {
    Object.assign(this, makeScene(lib.THREE, gltf, canvas));
    this.info = info;
    this.index = Object.fromEntries(info.names.map((n, i) => [n, i]));
    this.weights = new Float32Array(info.names.length);
    this.jaw = info.names.map((n) => config.jaw[info.aliases[n] || n] || 0);
    this.mixer = new lib.THREE.AnimationMixer(gltf.scene);
    this.clips = gltf.animations;
    this.clip = 0;
    this.action = null;
    this.active = false;
    this.playing = false;
    this.time = 0;
    this.last = null;
    this.pending = false;
    this.orbit = new lib.OrbitControls(this.camera, this.renderer.domElement);
    this.orbit.target.copy(this.centre);
    this.orbit.update();
    this.orbit.saveState();
    this.orbit.addEventListener('change', () => this.request());
    this.ui = makeControls(this, info);
    this.selectClip(0);
  }

  setWeight(name, w) {
    this.stopClip();
    this.weights[this.index[name]] = w;
    this.apply();
  }

  selectClip(k) {
    this.stopClip();
    this.clip = k;
    this.time = 0;
    const c = this.info.clips[k];
    this.ui.time.max = c ? String(c.duration) : '1';
    this.apply();
  }

  // The clip drives the weights from here on; the sliders show them.
  startClip() {
    const clip = this.clips[this.clip];
    if (!clip || this.active) return;
    this.action = this.mixer.clipAction(clip);
    this.action.reset().play();
    this.active = true;
  }

  stopClip() {
    if (!this.active) return;
    this.weights.set(this.info.face.morphTargetInfluences);
    this.action.stop();
    this.active = false;
    this.playing = false;
    this.ui.play.textContent = 'Play';
  }

  togglePlay() {
    if (!this.active) this.startClip();
    if (!this.active) return;
    this.playing = !this.playing;
    this.last = null;
    this.ui.play.textContent = this.playing ? 'Pause' : 'Play';
    this.apply();
  }

  scrub(t) {
    this.startClip();
    this.playing = false;
    this.ui.play.textContent = 'Play';
    this.time = t;
    this.apply();
  }

  reset() {
    this.stopClip();
    this.weights.fill(0);
    this.time = 0;
    this.orbit.reset();
    this.apply();
  }

  // The weights onto the meshes and the sliders, then a frame.
  apply() {
    const face = this.info.face;
    if (this.active) {
      const d = this.info.clips[this.clip].duration;
      this.mixer.setTime(Math.min(this.time, d * (1 - 1e-6)));
    } else {
      this.weights.forEach((v, i) => (face.morphTargetInfluences[i] = v));
    }
    const w = face.morphTargetInfluences;
    let jaw = 0;
    for (let i = 0; i < w.length; ++i) jaw += w[i] * this.jaw[i];
    if (this.info.teeth) this.info.teeth.morphTargetInfluences[0] = Math.max(0, jaw);
    this.teethWeight = jaw;
    for (const [n, s] of Object.entries(this.ui.sliders)) {
      const v = w[this.index[n]];
      if (this.active) s.input.value = String(v);
      s.shown.value = v.toFixed(2);
    }
    this.ui.time.value = String(this.time);
    this.ui.clock.value = `${this.time.toFixed(2)} s`;
    this.request();
  }

  request() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame((now) => this.frame(now));
  }

  frame(now) {
    this.pending = false;
    if (this.playing) {
      const d = this.info.clips[this.clip].duration;
      if (this.last !== null) this.time = (this.time + (now - this.last) / 1000) % d;
      this.last = now;
      this.apply();
    }
    this.renderer.render(this.scene, this.camera);
  }

  // The weights that are not zero, by name.
  nonZero() {
    const w = this.info.face.morphTargetInfluences;
    const out = {};
    this.info.names.forEach((n, i) => {
      if (w[i] !== 0) out[n] = Math.round(w[i] * 1e4) / 1e4;
    });
    return out;
  }
}

// The hash's requests, through the controls' own events.
function applyHash(view, request) {
  const applied = {};
  for (const [name, w] of request.morph) {
    const s = view.ui.sliders[name];
    if (!s || !Number.isFinite(w)) continue;
    s.input.value = String(w);
    s.input.dispatchEvent(new Event('input'));
    applied[name] = Number(s.input.value);
  }
  if (request.clip) {
    const k = view.info.clips.findIndex((c) => c.name === request.clip[0]);
    if (k >= 0) {
      view.ui.select.value = String(k);
      view.ui.select.dispatchEvent(new Event('change'));
      view.ui.time.value = String(request.clip[1]);
      view.ui.time.dispatchEvent(new Event('input'));
      applied['clip:' + request.clip[0]] = Number(view.ui.time.value);
    }
  }
  return applied;
}

function report(info, webgl, extra) {
  const groups = Object.fromEntries(Object.entries(info.groups).map(([g, n]) => [g, n.length]));
  console.log('sabiom_view: ' + JSON.stringify({
    webgl, targets: info.names, groups, clips: info.clips, ...extra }));
}

async function main() {
  const lib = await loadThree();
  const gltf = await parseGlb(lib.GLTFLoader, glbBuffer());
  const info = describe(gltf);
  if (!info.face) throw new Error('the .glb has no mesh with morph targets');
  if (!hasWebgl()) {
    say('The 3D view needs WebGL, which this browser has turned off. The pictures below show ' +
        'the same face.');
    report(info, false, {});
    return;
  }
  const canvas = document.getElementById('view3d-canvas');
  canvas.hidden = false;
  const view = new View(lib, gltf, info, canvas);
  say('Drag to turn the face, scroll to zoom; the sliders set each morph target\'s weight.');
  const applied = applyHash(view, hashRequests());
  // The first frame now, not at the next animation frame, so that the report follows it.
  view.frame(performance.now());
  const r = canvas.getBoundingClientRect();
  report(info, true, {
    applied, weights: view.nonZero(), teeth: view.teethWeight,
    canvas: [r.left + scrollX, r.top + scrollY, r.width, r.height].map(Math.round) });
}

main().catch((e) => {
  say('The 3D view could not start: ' + e.message);
  console.error('sabiom_view: cannot start: ' + (e.stack || e));
});
