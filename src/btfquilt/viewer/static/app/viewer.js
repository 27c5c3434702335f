// The viewer: loads the render package, keeps the state and draws a frame when it changes.
// Two forms of the material can be shown, each a program with its textures: the compressed
// one and, where the package holds it, the dense sample (loaded on first use). Before a frame
// that changed, a small linear probe of it sets the automatic exposure and keeps the camera
// from losing the object; the view's state is kept in the URL (state.js). The environment's
// table is built on the page from the package's maps or a dropped .hdr file (environment.js),
// once per map.
import { check } from "./check.js";
import { Controls, SHORTCUTS, frameMesh, limitCamera, orbitLights, viewLimits } from "./controls.js";
import { MAX_HDR_BYTES, backgroundPixels, buildTable, decodeHdr, downsample } from "./environment.js";
import { MAX_FILE_BYTES, parseMeshFile } from "./meshfile.js";
import { fetchDense, fetchEnvironment, fetchMesh, fetchTextures, loadManifest, loadShaders } from "./package.js";
import { Renderer, lightsReach } from "./renderer.js";
import { applyUpdate, checkKeys, copyState, defaultState, stateFromHash, stateToHash } from "./state.js";
import {
  FrameStatus, addEnvOption, addMeshOption, downloadCanvas, fillHelp, fillPanel, hideProblem, panelInset, placeHandles, showDenseLoading, showError, showGpuMemory, showNotice, showProblem,
  syncEnvironment, syncExposure, syncLights, syncPanel, toggleHelp,
} from "./ui.js";

// Automatic resolution: a full-resolution frame follows once the view has been still this long.
const REFINE_AFTER_MS = 250;
// The automatic exposure (btfquilt.render.exposure, as `render --exposure auto`): the 99th
// percentile of the lit pixels' luminance (mean of R, G, B, linear) goes to this level.
const AUTO_EXPOSURE_LEVEL = 0.9;
const MAX_EXPOSURE = 1e12;
// A frame whose mesh covers less than this fraction of the probe is lost (empty, or the object
// a speck): the camera move that made it is undone.
const MIN_COVERED = 0.005;
// The URL is rewritten at most this often (ms) while the view changes.
const URL_EVERY_MS = 250;
// Below this width (CSS pixels) the page opens with the panel hidden.
const NARROW = 720;

// The value at fraction q of the sorted values (linear interpolation, as numpy.percentile).
function percentile(values, q) {
  const a = Float64Array.from(values).sort();
  const x = q * (a.length - 1);
  const i = Math.floor(x);
  return i + 1 < a.length ? a[i] + (x - i) * (a[i + 1] - a[i]) : a[i];
}

export class Viewer {
  constructor(canvas) {
    this.canvas = canvas;
    this.dirty = true;
    this.stats = {};
    this.sources = {};
    this.liveUntil = 0;
    this.frameStatus = new FrameStatus();
    this.checkView = false; // a camera move since the last probe: undo it if the frame is empty
    this.lastGood = null; // the last camera whose frame showed the mesh
    this.probed = ""; // what the last probe saw (probeKey)
    this.unlit = false; // no light reached a visible vertex at the last probe
    this.files = 0; // mesh files opened
    this.envFiles = 0; // environment maps opened
    this.envs = new Map(); // name -> {label, map (ENV_PIXELS), background, table (once built)}
    this.envShown = ""; // the environment (name and intensity) on the GPU
    this.hash = ""; // the URL fragment last written
    this.hashAt = 0;
  }

  // -- loading ------------------------------------------------------------------------------
  async init() {
    const r = new Renderer(this.canvas, () => showError("the WebGL context was lost; reload the page"));
    this.renderer = r;
    const mat = await loadManifest();
    this.stats.materialJsonMs = performance.now();
    this.mat = mat;
    this.maxLights = mat.max_lights;
    r.setMaterial(mat);
    // The shader files first (small, needed first), then the textures and the first mesh.
    const library = loadShaders(mat);
    const raw = mat.variants.raw;
    const buffers = Promise.all([this.fetchTextures(mat.textures), raw ? this.fetchTextures(raw.textures) : []]);
    const meshFiles = fetchMesh(mat, mat.initial_mesh);
    const envFiles = fetchEnvironment(mat);
    // Compile while the textures arrive: the GPU process works through the commands meanwhile.
    this.library = await library;
    const pending = r.startForm(this.library, mat.defines);
    this.sources = pending.sources;
    this.stats.shadersMs = performance.now();
    const [main, rawTextures] = await buffers;
    this.stats.texturesMs = performance.now();
    const program = r.linkProgram(pending);
    this.stats.programMs = performance.now();
    r.addForm("main", program, { uniforms: mat.uniforms, raw }, main, rawTextures);
    const env = await envFiles;
    this.envSpec = env;
    for (const m of env ? env.maps : []) this.envs.set(m.name, { label: m.label, map: m, background: m });
    this.state = defaultState(env ? env.spec.initial : null);
    this.state.panel = window.innerWidth >= NARROW;
    this.buildUI(); // before the mesh: framing it measures the panel
    await this.setMesh(mat.initial_mesh, await meshFiles);
    await this.applyHash(location.hash); // before the first table: the address may name another
    // The fragment the user gave (the page may have rewritten the address since).
    window.addEventListener("hashchange", (e) => this.applyHash(new URL(e.newURL).hash));
    r.checkNoError("while setting up");
    this.syncUI();
    this.stats.uploadMs = performance.now();
    // The first frame before the environment's table, which takes seconds on a software GL: the
    // fill lights it until the table is there.
    this.timedDraw(1); // waits for the first frame, and learns what a frame costs
    this.stats.firstFrameMs = performance.now();
    this.showEnvironment();
    this.stats.envTableMs = performance.now();
    this.stats.envBuildMs = this.envBuildMs || 0; // a duration: building the table
    this.probed = null; // the same state, lit otherwise: expose it again
    this.probe();
    this.timedDraw(1);
    requestAnimationFrame((t) => this.loop(t));
  }

  fetchTextures(specs) {
    return fetchTextures(specs, (file) => this.renderer.uploaded.has(file));
  }

  // The dense sample's form, fetched, compiled and uploaded on first use.
  loadDense() {
    const announced = this.mat.variants.dense;
    check(announced, "dense: this package holds no dense sample");
    if (!this.densePending) {
      showDenseLoading(announced.info.gpu_bytes_total);
      this.densePending = (async () => {
        const d = await fetchDense(this.mat);
        const r = this.renderer;
        const pending = r.startForm(this.library, d.defines);
        const [textures, raw] = await Promise.all([this.fetchTextures(d.textures), d.raw ? this.fetchTextures(d.raw.textures) : []]);
        r.addForm("dense", r.linkProgram(pending), d, textures, raw);
        this.sources.dense = pending.sources;
        showGpuMemory(r.gpuBytes);
      })();
    }
    return this.densePending;
  }

  // Show mesh `name` (`loaded`: its files, where fetched already), framed as frameMesh does.
  async setMesh(name, loaded = null) {
    if (name === this.state.mesh) return;
    const meshes = this.renderer.meshes;
    if (!meshes.has(name)) this.renderer.addMesh(name, loaded || (await fetchMesh(this.mat, name)));
    // The default light was placed for the plane.
    const previous = meshes.get(this.state.mesh) || { center: [0, 0, 0], radius: Math.SQRT2 };
    this.state.mesh = name;
    this.lastGood = null;
    frameMesh(this.state, meshes.get(name), previous, this.freeAspect());
    this.limitView();
    this.dirty = true;
  }

  currentMesh() {
    return this.renderer.meshes.get(this.state.mesh);
  }

  // Where the camera and the lights may go about the current mesh (controls.js).
  limits() {
    return viewLimits(this.currentMesh());
  }

  // The camera and the lights moved into the current mesh's limits.
  limitView() {
    const lim = this.limits();
    limitCamera(this.state.camera, lim);
    const c = this.currentMesh().center;
    for (const l of this.state.lights) {
      const dy = l.position[1] - c[1];
      const d = Math.hypot(l.position[0] - c[0], dy, l.position[2] - c[2]);
      const least = d * Math.sin((lim.lightElevation[0] * Math.PI) / 180);
      if (d > 0 && dy < least) l.position = [l.position[0], c[1] + least, l.position[2]];
    }
  }

  // The user moved the camera: draw it, and undo the move if the frame comes out empty.
  cameraMoved() {
    this.checkView = true;
    this.dirty = true;
  }

  // Width / height of the canvas's part that the panel leaves free.
  freeAspect() {
    const c = this.canvas;
    return Math.max(c.clientWidth - panelInset(c), 1) / Math.max(c.clientHeight, 1);
  }

  // Frame the object in the free part, the camera's angles kept ("f").
  frame() {
    const m = this.currentMesh();
    const lights = this.state.lights;
    frameMesh(this.state, m, m, this.freeAspect());
    this.state.lights = lights;
    this.limitView();
    this.cameraMoved();
  }

  // The default camera, framed ("r", Reset view).
  resetView() {
    const m = this.currentMesh();
    this.state.camera = null;
    frameMesh(this.state, m, m, this.freeAspect());
    this.limitView();
    this.cameraMoved();
  }

  // -- mesh files -----------------------------------------------------------------------------
  // Show the material on the mesh of a dropped or picked file; a file it cannot read is said so
  // in the error box, and the view stays as it was.
  async openMeshFile(file) {
    try {
      check(file.size <= MAX_FILE_BYTES, `${(file.size / 2 ** 20).toFixed(0)} MiB; expected at most ${MAX_FILE_BYTES / 2 ** 20} MiB`);
      const mesh = parseMeshFile(file.name, await file.arrayBuffer());
      const name = `file-${++this.files}`;
      this.renderer.addMesh(name, mesh);
      this.renderer.checkNoError(`uploading ${file.name}`);
      addMeshOption(name, file.name);
      await this.setMesh(name);
      this.syncUI();
      hideProblem();
      const spec = mesh.spec;
      this.notice(`${file.name}: ${spec.vertex_count} vertices, ${spec.index_count / 3} triangles` + (mesh.notes.length ? `; ${mesh.notes.join("; ")}` : ""));
    } catch (e) {
      showProblem("btfquilt viewer: cannot show this mesh", `${file.name}: ${e.message || e}`);
    }
  }

  // -- the environment -----------------------------------------------------------------------
  // The table of environment `name` (built on first use).
  environmentTable(name) {
    const e = this.envs.get(name);
    check(e, `env ${name}: expected one of none, ${[...this.envs.keys()].join(", ")}`);
    if (!e.table) {
      e.table = buildTable(e.map.radiance, this.envSpec.spec, this.mat.defines, this.envSpec.functions);
      this.envBuildMs = e.table.ms;
    }
    return e.table;
  }

  // The state's environment on the GPU: its table and its background at its intensity.
  showEnvironment() {
    const s = this.state;
    if (s.env === "none") return;
    const key = `${s.env}\n${s.envIntensity}`;
    if (key === this.envShown) return;
    const r = this.renderer;
    if (!this.envShown.startsWith(`${s.env}\n`)) {
      r.setEnvironment(this.environmentTable(s.env));
      showGpuMemory(r.gpuBytes);
    }
    r.setBackground(this.envs.get(s.env).background, s.envIntensity);
    this.envShown = key;
  }

  // Light by the equirectangular Radiance map of a dropped or picked file; a file it cannot read
  // is said so in the error box, and the view stays as it was.
  async openEnvironmentFile(file) {
    try {
      check(/\.(hdr|pic)$/i.test(file.name), "expected a Radiance .hdr map (an .exr map: give it to btfquilt view or export --env)");
      check(this.envSpec, "this package has no environment lighting");
      check(file.size <= MAX_HDR_BYTES, `${(file.size / 2 ** 20).toFixed(0)} MiB; expected at most ${MAX_HDR_BYTES / 2 ** 20} MiB`);
      const full = decodeHdr(new Uint8Array(await file.arrayBuffer()));
      const [cols, rows] = this.envSpec.spec.pixels;
      const map = { rows, cols, radiance: downsample(full, cols, rows) };
      const name = `file-${++this.envFiles}`;
      this.envs.set(name, { label: file.name, map, background: backgroundPixels(full) });
      addEnvOption(name, `${file.name} (file)`);
      await this.setState({ env: name });
      hideProblem();
      this.notice(`${file.name}: ${full.cols}x${full.rows} pixels, lighting the material`);
    } catch (e) {
      showProblem("btfquilt viewer: cannot light by this map", `${file.name}: ${e.message || e}`);
    }
  }

  // -- the view in the URL --------------------------------------------------------------------
  // Apply the view of URL fragment `hash`; one that is not a view is ignored, and said so.
  async applyHash(hash) {
    let n;
    try {
      n = stateFromHash(hash, this.state, this.maxLights);
    } catch (e) {
      showProblem("btfquilt viewer: the view in the address was ignored", e.message);
      return;
    }
    if (!n) return;
    const skipped = [];
    if (n.mesh !== undefined && !this.mat.meshes.some((m) => m.name === n.mesh) && !this.renderer.meshes.has(n.mesh)) {
      skipped.push(`mesh ${n.mesh}: not in this package (a mesh file opened in the page is not kept)`);
      delete n.mesh;
    }
    if (n.dense && !this.mat.variants.dense) {
      skipped.push("dense: this package holds no dense sample");
      delete n.dense;
    }
    if (n.env !== undefined && n.env !== "none" && !this.envs.has(n.env)) {
      skipped.push(`env ${n.env}: not in this package (a map opened in the page is not kept)`);
      delete n.env;
    }
    try {
      await this.setState(n);
      this.limitView();
      this.checkView = true;
      this.hash = hash;
    } catch (e) {
      skipped.push(String(e.message || e));
    }
    if (skipped.length) showProblem("btfquilt viewer: part of the view in the address was ignored", skipped.join("; "));
  }

  writeHash(t) {
    if (t - this.hashAt < URL_EVERY_MS) return;
    this.hashAt = t;
    const h = stateToHash(this.state);
    if (h === this.hash) return;
    this.hash = h;
    history.replaceState(null, "", h);
  }

  // -- the help and the status line -----------------------------------------------------------
  toggleHelp(show) {
    toggleHelp(show);
  }

  dismiss() {
    hideProblem();
  }

  notice(text) {
    this.noticeText = text;
    this.noticeUntil = performance.now() + 6000;
    showNotice(text);
  }

  // -- drawing ------------------------------------------------------------------------------
  draw(scale = 1) {
    const c = this.canvas;
    this.renderer.shiftX = c.clientWidth > 0 ? -panelInset(c) / c.clientWidth : 0;
    if (this.state.exposureAuto || this.checkView) this.probe();
    this.renderer.draw(this.state, scale);
    this.dirty = false;
    placeHandles(this.state, this.renderer.viewProjection(this.state.camera), this.canvas, (e, i) => this.controls.startDrag(e, "light", i));
  }

  // What a probe depends on.
  probeKey() {
    const s = this.state;
    return JSON.stringify([s.mesh, s.camera, s.lights, s.env, s.envRotation, s.envIntensity, s.uvScale, s.rawSample, s.dense, s.filter, this.renderer.shiftX, this.canvas.width / this.canvas.height]);
  }

  // Probe the frame: undo a camera move that lost the object (or frame the object where no
  // earlier camera showed it), and set the automatic exposure from the lit pixels. Without an
  // environment lighting the frame, the exposure's probe has the fill at full strength: every
  // light reaches every point there (from the camera's direction where it is below the point's
  // horizon), so a light moved behind the object, lighting a rim only, leaves the exposure
  // where it was and the unlit side shows at the fill's level. The environment reaches every
  // point itself.
  probe() {
    const key = this.probeKey();
    if (key === this.probed && !this.checkView) return;
    const r = this.renderer;
    const fill = r.envLights(this.state) ? 0 : 1;
    let p = r.probe(this.state, fill);
    if (this.checkView && p.covered < MIN_COVERED * p.total) {
      if (this.lastGood) this.state.camera = { ...this.lastGood };
      else {
        const m = this.currentMesh();
        frameMesh(this.state, m, m, this.freeAspect()); // the lights stay where they are
      }
      p = r.probe(this.state, fill);
    }
    this.checkView = false;
    if (p.covered >= MIN_COVERED * p.total) this.lastGood = { ...this.state.camera };
    this.unlit = fill > 0 && p.covered > 0 && !lightsReach(this.currentMesh(), this.state.camera.eye, this.state.lights);
    if (this.state.exposureAuto && p.lit.length) {
      this.state.exposure = Math.min(AUTO_EXPOSURE_LEVEL / Math.max(percentile(p.lit, 0.99), 1e-6), MAX_EXPOSURE);
      syncExposure(this.state);
    }
    this.probed = this.probeKey();
  }

  // RGBA bytes of a fresh frame, top row first.
  readPixels() {
    this.draw();
    return this.renderer.readPixels();
  }

  // Frame times in ms, each synchronized by a 1-pixel readPixels inside the timed region.
  timeFrames(n, scale = 1) {
    const times = [];
    for (let i = 0; i < n; ++i) times.push(this.timedDraw(scale));
    return times;
  }

  // Draw at `scale` and wait for the frame: learn the cost of a pixel.
  timedDraw(scale) {
    const t = performance.now();
    this.draw(scale);
    this.renderer.waitForFrame();
    return this.renderer.learnFrameCost(performance.now() - t);
  }

  // The view is moving (a drag, the wheel): frames at the automatic resolution for a while.
  live(ms = REFINE_AFTER_MS) {
    this.liveUntil = Math.max(this.liveUntil, performance.now() + ms);
  }

  loop(t) {
    requestAnimationFrame((tt) => this.loop(tt));
    const s = this.state;
    const r = this.renderer;
    const dt = this.last === undefined ? 0 : Math.min(t - this.last, 100) / 1000;
    this.last = t;
    if (s.orbitLight && dt > 0) {
      orbitLights(s.lights, this.currentMesh().center, dt);
      this.syncLightUI();
      this.dirty = true;
    }
    const moving = s.orbitLight || s.continuous || this.controls.dragging || performance.now() < this.liveUntil;
    const scale = s.resolution === "auto" ? (moving ? r.autoScale : 1) : Number(s.resolution);
    if (this.dirty || s.continuous || scale !== r.drawnScale) {
      this.timedDraw(scale);
      this.frameStatus.count(t);
    }
    this.frameStatus.show(t, { live: s.continuous || s.orbitLight, frameMs: r.frameMs, width: this.canvas.width, height: this.canvas.height, drawnScale: r.drawnScale });
    if (this.unlit) showNotice("no light reaches the visible surface (the fill light shows it): drag a light's dot, or press l to add one");
    else if (this.noticeText && performance.now() < this.noticeUntil) showNotice(this.noticeText);
    else showNotice("");
    this.writeHash(t);
  }

  screenshot() {
    this.draw(); // toBlob reads the drawing buffer drawn in this task
    downloadCanvas(this.canvas, `${this.mat.info.name}-${this.state.mesh}.png`);
  }

  // -- state --------------------------------------------------------------------------------
  getState() {
    return { ...copyState(this.state), size: [this.canvas.width, this.canvas.height], autoScale: this.renderer.autoScale };
  }

  async setState(n) {
    checkKeys(n);
    if (n.env !== undefined && n.env !== "none") this.environmentTable(n.env); // an unknown one throws here
    if (n.mesh !== undefined) await this.setMesh(n.mesh);
    if (n.dense) await this.loadDense();
    applyUpdate(this.state, n, this.maxLights);
    this.showEnvironment();
    this.syncUI();
    this.dirty = true;
    return this.getState();
  }

  // setState from the panel: a failure is shown on the page.
  update(n) {
    this.setState(n).catch((e) => showError(String(e.message || e)));
  }

  // -- the panel ----------------------------------------------------------------------------
  buildUI() {
    fillPanel(this.mat, this.renderer.gpuBytes);
    for (const [name, e] of this.envs) addEnvOption(name, e.label);
    fillHelp(SHORTCUTS.map(([keys, does]) => [keys, does]));
    this.controls = new Controls(this);
    this.syncUI();
  }

  syncLightUI() {
    syncLights(this.state, this.maxLights, (i) => {
      this.state.selectedLight = i;
      this.syncUI();
      this.dirty = true;
    });
  }

  syncUI() {
    if (!this.controls) return; // before buildUI
    syncPanel(this.state, this.mat.info);
    syncEnvironment(this.state, Boolean(this.envSpec));
    this.syncLightUI();
  }
}
