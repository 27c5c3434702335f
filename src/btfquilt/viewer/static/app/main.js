// The btfquilt viewer: a material's render package on a mesh, in WebGL2, with the shader files
// of btfquilt.render (see docs/viewer.md). One frame is what btfquilt.render.renderer.Renderer
// draws for the same camera, lights and settings.
//
// Two forms of the material can be shown, each a program with its textures: the compressed one
// and, where the package holds it, the dense sample (loaded on first use).
//
// Test hook: window.btfquilt = {ready, setState(s), getState(), renderOnce(), readPixels(),
// timeFrames(n), shaderSources(), stats, info}.

import * as M from "./math.js";
import { loadLibrary, shaderSource } from "./glsl.js";
import { activeUniforms, createMesh, finishProgram, setUniform, startProgram, uploadTexture } from "./gl.js";

const PACKAGE = "package/";
const SHADERS = "shaders/";
const PACKAGE_FORMAT = "btfquilt-render-package";
const PACKAGE_VERSION = 1;
const FILTERS = { nearest: 0, bilinear: 1, full: 2 };
const TONEMAPS = { clip: 0, reinhard: 1, aces: 2 };
const OVERLAYS = { none: 0, "quilting-map": 1, seams: 2 };
const OUTPUTS = { display: 0, linear: 1, st: 2, view: 3, light: 4 };
const RESOLUTIONS = { auto: 0, 1: 1, 0.5: 0.5, 0.25: 0.25 };
const BACKGROUND = [0.06, 0.06, 0.07]; // the renderer's default
const ORBIT_LIGHT_DEG_PER_S = 45;
// Automatic resolution: while the view moves, frames are drawn at the largest of these scales
// (of the canvas's pixels per side) that keeps a frame near FRAME_TARGET_MS; a full-resolution
// frame follows once the view has been still for REFINE_AFTER_MS.
const SCALES = [1, 0.7, 0.5, 0.35, 0.25];
const FRAME_TARGET_MS = 50;
const REFINE_AFTER_MS = 250;
const $ = (id) => document.getElementById(id);

async function fetchOk(url) {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`${url}: HTTP ${r.status} ${r.statusText}`);
  return r;
}
const fetchJSON = async (url) => (await fetchOk(url)).json();
const fetchBuffer = async (url) => (await fetchOk(url)).arrayBuffer();

const srgbToLinear = (s) => (s <= 0.04045 ? s / 12.92 : ((s + 0.055) / 1.055) ** 2.4);
const linearToSrgb = (c) => (c <= 0.0031308 ? 12.92 * c : 1.055 * c ** (1 / 2.4) - 0.055);
function hexToLinear(hex) {
  const n = parseInt(hex.slice(1), 16);
  return [(n >> 16) & 255, (n >> 8) & 255, n & 255].map((v) => srgbToLinear(v / 255));
}
function linearToHex(c) {
  const v = c.map((x) => Math.round(255 * linearToSrgb(M.clamp(x, 0, 1))));
  return "#" + v.map((x) => x.toString(16).padStart(2, "0")).join("");
}
const mib = (bytes) => `${(bytes / 2 ** 20).toFixed(2)} MiB`;

function check(cond, message) {
  if (!cond) throw new Error(message);
}
function vec3(v, what) {
  check(Array.isArray(v) && v.length === 3 && v.every(Number.isFinite), `${what}: expected 3 finite numbers`);
  return v.map(Number);
}

class Viewer {
  constructor(canvas) {
    this.canvas = canvas;
    this.meshes = new Map(); // name -> {vao, count, bytes, spec, center, radius}
    this.dirty = true;
    this.selected = 0;
    this.frames = [];
    this.stats = {};
    this.autoScale = 1;
    this.drawnScale = 1;
    this.liveUntil = 0;
    this.sources = {};
    this.uploaded = new Map(); // package file -> texture: forms and variants share files
    this.gpuBytes = 0;
  }

  // -- loading ------------------------------------------------------------------------------
  async init() {
    const gl = this.canvas.getContext("webgl2", {
      antialias: false, // the renderer draws without multisampling
      alpha: false,
      depth: true,
      stencil: false,
      preserveDrawingBuffer: false,
      powerPreference: "high-performance",
    });
    if (!gl) throw new Error("WebGL2 is not available in this browser (or it is disabled)");
    this.gl = gl;
    // generateMipmap on RGBA16F needs it (a colour-renderable format).
    if (!gl.getExtension("EXT_color_buffer_float")) {
      throw new Error("this browser's WebGL2 lacks EXT_color_buffer_float (mipmaps of half floats)");
    }
    this.canvas.addEventListener("webglcontextlost", (e) => {
      e.preventDefault();
      showError("the WebGL context was lost; reload the page");
    });
    const mat = await fetchJSON(PACKAGE + "material.json");
    this.stats.materialJsonMs = performance.now();
    check(mat.format === PACKAGE_FORMAT, `material.json: expected format ${PACKAGE_FORMAT}`);
    check(mat.version <= PACKAGE_VERSION, `material.json: version ${mat.version} is newer than this viewer reads`);
    this.mat = mat;
    this.maxLights = mat.max_lights;
    // The shader files first (small, needed first), then the textures and the first mesh.
    const library = loadLibrary(SHADERS, [mat.glsl.vertex, mat.glsl.fragment, ...(mat.glsl.files || [])]);
    const raw = mat.variants.raw;
    const buffers = Promise.all([this.fetchTextures(mat.textures), raw ? this.fetchTextures(raw.textures) : []]);
    const meshSpec = this.fetchMesh(mat.initial_mesh);
    // Compile while the textures arrive: the GPU process works through the commands meanwhile.
    this.library = await library;
    const pending = this.startForm(mat.defines);
    this.sources = pending.sources;
    this.stats.shadersMs = performance.now();
    const [main, rawTextures] = await buffers;
    this.stats.texturesMs = performance.now();
    const program = finishProgram(gl, pending);
    this.stats.programMs = performance.now();
    this.main = this.makeForm(program, { uniforms: mat.uniforms, raw }, main, rawTextures);
    this.state = this.defaultState();
    await this.setMesh(mat.initial_mesh, await meshSpec);
    const err = gl.getError();
    check(err === gl.NO_ERROR, `WebGL error 0x${err.toString(16)} while setting up`);
    this.buildUI();
    this.stats.uploadMs = performance.now();
    this.timedDraw(1); // waits for the first frame, and learns what a frame costs
    this.stats.firstFrameMs = performance.now();
    requestAnimationFrame((t) => this.loop(t));
  }

  // [name, spec, buffer] of each texture; null for a file already uploaded.
  fetchTextures(specs) {
    return Promise.all(
      Object.entries(specs).map(async ([n, t]) => [n, t, this.uploaded.has(t.file) ? null : await fetchBuffer(PACKAGE + t.file)]),
    );
  }

  // Compile and link a program of the material's shader files with `defines` (not waited for).
  startForm(defines) {
    const g = this.mat.glsl;
    const sources = {
      vertex: shaderSource(g.vertex, defines, g.prelude, this.library),
      fragment: shaderSource(g.fragment, defines, g.prelude, this.library),
    };
    return { ...startProgram(this.gl, sources.vertex, sources.fragment), sources };
  }

  // A form: its program, its textures on fixed units (their sampler uniforms set), the
  // uniform values of the package, and its raw-sample variant (textures and uniforms).
  makeForm(program, spec, textures, rawTextures) {
    const gl = this.gl;
    const form = { program, uniforms: activeUniforms(gl, program), units: new Map(), textures: new Map(), rawTextures: new Map(), values: spec.uniforms, raw: spec.raw };
    const upload = (t, buf) => {
      if (!this.uploaded.has(t.file)) {
        const tex = uploadTexture(gl, t, buf);
        this.uploaded.set(t.file, tex);
        this.gpuBytes += tex.bytes;
      }
      return this.uploaded.get(t.file);
    };
    textures.forEach(([name, t, buf], unit) => {
      form.units.set(name, unit);
      form.textures.set(name, upload(t, buf));
    });
    for (const [name, t, buf] of rawTextures) form.rawTextures.set(name, upload(t, buf));
    gl.useProgram(program);
    for (const [name, unit] of form.units) setUniform(gl, form.uniforms, name, unit);
    return form;
  }

  // The dense sample's form, fetched, compiled and uploaded on first use.
  loadDense() {
    const d = this.mat.variants.dense;
    check(d, "dense: this package holds no dense sample");
    if (!this.densePending) {
      $("info-shown").textContent = `loading the dense sample (${mib(d.info.gpu_bytes_total)})…`;
      this.densePending = (async () => {
        const pending = this.startForm(d.defines);
        const [textures, raw] = await Promise.all([this.fetchTextures(d.textures), d.raw ? this.fetchTextures(d.raw.textures) : []]);
        this.dense = this.makeForm(finishProgram(this.gl, pending), d, textures, raw);
        this.sources.dense = pending.sources;
        $("info-gpu").textContent = mib(this.gpuBytes);
      })();
    }
    return this.densePending;
  }

  async fetchMesh(name) {
    const entry = this.mat.meshes.find((m) => m.name === name);
    check(entry, `no mesh ${name}; expected one of ${this.mat.meshes.map((m) => m.name).join(", ")}`);
    const spec = await fetchJSON(PACKAGE + entry.file);
    const dir = PACKAGE + entry.file.slice(0, entry.file.lastIndexOf("/") + 1);
    const [v, i] = await Promise.all([fetchBuffer(dir + spec.vertices), fetchBuffer(dir + spec.indices)]);
    return { spec, v, i };
  }

  async setMesh(name, loaded = null) {
    if (name === this.state.mesh) return;
    if (!this.meshes.has(name)) {
      const { spec, v, i } = loaded || (await this.fetchMesh(name));
      const m = createMesh(this.gl, this.main.program, spec, v, i); // attributes: fixed locations
      const [lo, hi] = spec.bounds;
      m.center = M.scale(M.add(lo, hi), 0.5);
      m.radius = Math.max(M.length(M.sub(hi, lo)) / 2, 1e-6);
      this.meshes.set(name, m);
      this.gpuBytes += m.bytes;
    }
    // The default light was placed for the plane.
    const previous = this.meshes.get(this.state.mesh) || { center: [0, 0, 0], radius: Math.SQRT2 };
    this.state.mesh = name;
    this.frame(this.meshes.get(name), previous);
    this.dirty = true;
  }

  // Frame mesh m: the camera keeps its angles, the lights their angles about the object.
  frame(m, previous) {
    const s = this.state;
    const units = m.radius > 20 || m.radius < 0.05 ? m.radius : 1;
    const old = s.camera ? M.toOrbit(M.sub(s.camera.eye, s.camera.target)) : { azimuth: 20, elevation: 40 };
    const dist = 3.2 * m.radius;
    s.camera = {
      eye: M.add(m.center, M.orbitPosition(old.azimuth, old.elevation, dist)),
      target: m.center.slice(),
      up: [0, 1, 0],
      fov: 40,
      near: 0.05 * units,
      far: 100 * units,
    };
    const from = previous.center;
    const ratio = m.radius / previous.radius;
    s.lights = s.lights.map((l) => {
      const o = M.toOrbit(M.sub(l.position, from));
      return {
        ...l,
        position: M.add(m.center, M.orbitPosition(o.azimuth, o.elevation, o.distance * ratio)),
        intensity: l.intensity * ratio * ratio,
      };
    });
  }

  defaultState() {
    const plane = { radius: Math.SQRT2, center: [0, 0, 0] };
    const d = 1.6 * plane.radius;
    return {
      mesh: null,
      camera: null,
      lights: [{ position: M.orbitPosition(45, 55, d), intensity: 2 * d * d, color: [1, 1, 1] }],
      exposure: 1,
      tonemap: "aces",
      filter: "full",
      overlay: "none",
      output: "display",
      uvScale: [1, 1],
      rawSample: false,
      dense: false,
      orbitLight: false,
      continuous: false,
      resolution: "auto",
      panel: true,
    };
  }

  // -- drawing ------------------------------------------------------------------------------
  // The drawing buffer: the canvas's device pixels, times `scale` per side.
  resize(scale) {
    const c = this.canvas;
    const dpr = (window.devicePixelRatio || 1) * scale;
    const w = Math.max(1, Math.round(c.clientWidth * dpr));
    const h = Math.max(1, Math.round(c.clientHeight * dpr));
    if (c.width !== w || c.height !== h) {
      c.width = w;
      c.height = h;
    }
  }

  viewProjection() {
    const cam = this.state.camera;
    const aspect = this.canvas.width / this.canvas.height;
    return M.multiply(M.perspective(cam.fov, aspect, cam.near, cam.far), M.lookAt(cam.eye, cam.target, cam.up));
  }

  draw(scale = 1) {
    this.resize(scale);
    this.drawnScale = scale;
    const gl = this.gl;
    const s = this.state;
    const form = s.dense ? this.dense : this.main;
    const u = (name, value) => setUniform(gl, form.uniforms, name, value);
    const display = s.output === "display";
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.viewport(0, 0, this.canvas.width, this.canvas.height);
    if (display) gl.clearColor(BACKGROUND[0], BACKGROUND[1], BACKGROUND[2], 1);
    else gl.clearColor(0, 0, 0, 0);
    gl.clearDepth(1);
    gl.enable(gl.DEPTH_TEST);
    gl.enable(gl.CULL_FACE); // as the headless renderer: back faces are never shaded
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.useProgram(form.program);
    const raw = s.rawSample && this.mat.variants.raw;
    const variant = raw && form.raw;
    for (const [name, value] of Object.entries(form.values)) {
      const v = variant && name in variant.uniforms ? variant.uniforms[name] : value;
      u(name, v.data);
    }
    u("u_model", M.identity());
    u("u_view_proj", this.viewProjection());
    u("u_normal_matrix", [1, 0, 0, 0, 1, 0, 0, 0, 1]);
    u("u_camera", s.camera.eye);
    const pos = new Array(3 * this.maxLights).fill(0);
    const col = new Array(3 * this.maxLights).fill(0);
    s.lights.forEach((l, i) => {
      for (let k = 0; k < 3; ++k) {
        pos[3 * i + k] = l.position[k];
        col[3 * i + k] = Math.fround(l.color[k]) * l.intensity;
      }
    });
    u("u_light_pos", pos);
    u("u_light_color", col);
    u("u_light_count", s.lights.length);
    const f = raw ? raw.uv_scale : [1, 1];
    u("u_uv_scale", [s.uvScale[0] * f[0], s.uvScale[1] * f[1]]);
    u("u_exposure", s.exposure);
    u("u_tonemap", TONEMAPS[s.tonemap]);
    u("u_filter", FILTERS[s.filter]);
    u("u_overlay", OVERLAYS[s.overlay]);
    u("u_output", OUTPUTS[s.output]);
    for (const [name, unit] of form.units) {
      const t = (variant && form.rawTextures.get(name)) || form.textures.get(name);
      gl.activeTexture(gl.TEXTURE0 + unit);
      gl.bindTexture(t.target, t.texture);
    }
    const m = this.meshes.get(s.mesh);
    gl.bindVertexArray(m.vao);
    gl.drawElements(gl.TRIANGLES, m.count, gl.UNSIGNED_INT, 0);
    gl.bindVertexArray(null);
    this.dirty = false;
    this.placeHandles();
  }

  // RGBA bytes of a fresh frame, top row first.
  readPixels() {
    this.draw();
    const gl = this.gl;
    const w = this.canvas.width;
    const h = this.canvas.height;
    const px = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
    const out = new Uint8Array(w * h * 4);
    for (let r = 0; r < h; ++r) out.set(px.subarray((h - 1 - r) * w * 4, (h - r) * w * 4), r * w * 4);
    return { width: w, height: h, data: out };
  }

  // Frame times in ms, each synchronized by a 1-pixel readPixels inside the timed region.
  timeFrames(n, scale = 1) {
    const times = [];
    for (let i = 0; i < n; ++i) times.push(this.timedDraw(scale));
    return times;
  }

  // Draw at `scale` and wait for the frame (a 1-pixel read): learn the cost of a pixel.
  timedDraw(scale) {
    const t = performance.now();
    this.draw(scale);
    this.gl.readPixels(0, 0, 1, 1, this.gl.RGBA, this.gl.UNSIGNED_BYTE, new Uint8Array(4));
    const ms = performance.now() - t;
    const perPixel = ms / (this.canvas.width * this.canvas.height);
    this.perPixel = this.perPixel === undefined ? perPixel : 0.6 * this.perPixel + 0.4 * perPixel;
    const full = this.canvas.clientWidth * this.canvas.clientHeight * (window.devicePixelRatio || 1) ** 2;
    const ideal = Math.sqrt(FRAME_TARGET_MS / Math.max(this.perPixel * full, 1e-9));
    this.autoScale = SCALES.find((x) => x <= ideal) || SCALES[SCALES.length - 1];
    this.frameMs = ms;
    return ms;
  }

  // The view is moving (a drag, the wheel): frames at the automatic resolution for a while.
  live(ms = REFINE_AFTER_MS) {
    this.liveUntil = Math.max(this.liveUntil, performance.now() + ms);
  }

  loop(t) {
    requestAnimationFrame((tt) => this.loop(tt));
    const s = this.state;
    const dt = this.last === undefined ? 0 : Math.min(t - this.last, 100) / 1000;
    this.last = t;
    if (s.orbitLight && dt > 0) {
      this.rotateLights(ORBIT_LIGHT_DEG_PER_S * dt);
      this.dirty = true;
    }
    const moving = s.orbitLight || s.continuous || this.dragging || performance.now() < this.liveUntil;
    const scale = s.resolution === "auto" ? (moving ? this.autoScale : 1) : Number(s.resolution);
    if (this.dirty || s.continuous || scale !== this.drawnScale) {
      this.timedDraw(scale);
      this.frames.push(t);
    }
    this.updateFps(t);
  }

  rotateLights(deg) {
    const c = this.meshes.get(this.state.mesh).center;
    for (const l of this.state.lights) {
      const o = M.toOrbit(M.sub(l.position, c));
      l.position = M.add(c, M.orbitPosition(o.azimuth + deg, o.elevation, o.distance));
    }
    this.syncLightUI();
  }

  updateFps(t) {
    while (this.frames.length && this.frames[0] < t - 1000) this.frames.shift();
    if (t - (this.fpsShown || 0) < 500) return;
    this.fpsShown = t;
    const n = this.frames.length;
    const live = this.state.continuous || this.state.orbitLight;
    const frame = this.frameMs === undefined ? "" : `, last frame ${this.frameMs.toFixed(1)} ms`;
    $("info-fps").textContent =
      live && n > 1 ? `${(((n - 1) * 1000) / (this.frames[n - 1] - this.frames[0])).toFixed(1)}${frame}` : `idle (renders on change${frame})`;
    $("info-size").textContent = `${this.canvas.width}×${this.canvas.height}` + (this.drawnScale < 1 ? ` (${Math.round(100 * this.drawnScale)}% while moving)` : "");
  }

  // -- state --------------------------------------------------------------------------------
  getState() {
    const s = this.state;
    return {
      mesh: s.mesh,
      camera: { eye: [...s.camera.eye], target: [...s.camera.target], up: [...s.camera.up], fov: s.camera.fov, near: s.camera.near, far: s.camera.far },
      lights: s.lights.map((l) => ({ position: [...l.position], intensity: l.intensity, color: [...l.color] })),
      exposure: s.exposure,
      tonemap: s.tonemap,
      filter: s.filter,
      overlay: s.overlay,
      output: s.output,
      uvScale: [...s.uvScale],
      rawSample: s.rawSample,
      dense: s.dense,
      orbitLight: s.orbitLight,
      continuous: s.continuous,
      resolution: s.resolution,
      panel: s.panel,
      selectedLight: this.selected,
      size: [this.canvas.width, this.canvas.height],
      autoScale: this.autoScale,
    };
  }

  async setState(n) {
    const known = ["mesh", "camera", "lights", "exposure", "tonemap", "filter", "overlay", "output", "uvScale", "rawSample", "dense", "orbitLight", "continuous", "resolution", "panel", "selectedLight"];
    for (const k of Object.keys(n)) check(known.includes(k), `setState: unknown key ${k}; expected ${known.join(", ")}`);
    const s = this.state;
    const pick = (k, table) => {
      if (n[k] === undefined) return;
      check(n[k] in table, `setState: ${k} ${n[k]}: expected one of ${Object.keys(table).join(", ")}`);
      s[k] = n[k];
    };
    if (n.mesh !== undefined) await this.setMesh(n.mesh);
    if (n.dense) await this.loadDense();
    if (n.camera !== undefined) {
      const c = n.camera;
      const cam = { ...s.camera };
      if (c.eye !== undefined) cam.eye = vec3(c.eye, "camera.eye");
      if (c.target !== undefined) cam.target = vec3(c.target, "camera.target");
      if (c.up !== undefined) cam.up = vec3(c.up, "camera.up");
      for (const k of ["fov", "near", "far"]) {
        if (c[k] !== undefined) {
          check(Number.isFinite(c[k]) && c[k] > 0, `camera.${k}: expected a positive number`);
          cam[k] = c[k];
        }
      }
      check(M.length(M.sub(cam.eye, cam.target)) > 0, "camera: the eye is at the target");
      check(cam.fov < 180 && cam.near < cam.far, "camera: expected fov < 180 and near < far");
      s.camera = cam;
    }
    if (n.lights !== undefined) {
      check(Array.isArray(n.lights) && n.lights.length >= 1 && n.lights.length <= this.maxLights, `lights: expected 1 to ${this.maxLights} point lights`);
      s.lights = n.lights.map((l, i) => {
        const intensity = l.intensity === undefined ? 1 : l.intensity;
        check(Number.isFinite(intensity) && intensity >= 0, `lights[${i}].intensity: expected >= 0`);
        const color = l.color === undefined ? [1, 1, 1] : vec3(l.color, `lights[${i}].color`);
        check(color.every((x) => x >= 0), `lights[${i}].color: expected values >= 0`);
        return { position: vec3(l.position, `lights[${i}].position`), intensity, color };
      });
      this.selected = Math.min(this.selected, s.lights.length - 1);
    }
    if (n.exposure !== undefined) {
      check(Number.isFinite(n.exposure) && n.exposure >= 0, "exposure: expected a number >= 0");
      s.exposure = n.exposure;
    }
    pick("tonemap", TONEMAPS);
    pick("filter", FILTERS);
    pick("overlay", OVERLAYS);
    pick("output", OUTPUTS);
    pick("resolution", RESOLUTIONS);
    if (n.uvScale !== undefined) {
      const v = typeof n.uvScale === "number" ? [n.uvScale, n.uvScale] : n.uvScale;
      check(Array.isArray(v) && v.length === 2 && v.every((x) => Number.isFinite(x) && x > 0), "uvScale: expected a positive number or two");
      s.uvScale = v.map(Number);
    }
    for (const k of ["rawSample", "dense", "orbitLight", "continuous", "panel"]) {
      if (n[k] !== undefined) s[k] = Boolean(n[k]);
    }
    if (n.selectedLight !== undefined) {
      check(Number.isInteger(n.selectedLight) && n.selectedLight >= 0 && n.selectedLight < s.lights.length, "selectedLight: expected a light's index");
      this.selected = n.selectedLight;
    }
    this.syncUI();
    this.dirty = true;
    return this.getState();
  }

  // -- interaction --------------------------------------------------------------------------
  orbitCamera(dAz, dEl) {
    const cam = this.state.camera;
    const o = M.toOrbit(M.sub(cam.eye, cam.target));
    const el = M.clamp(o.elevation + dEl, -89, 89);
    cam.eye = M.add(cam.target, M.orbitPosition(o.azimuth + dAz, el, o.distance));
    this.dirty = true;
  }

  pan(dx, dy) {
    const cam = this.state.camera;
    const f = M.normalize(M.sub(cam.target, cam.eye));
    const right = M.normalize(M.cross(f, cam.up));
    const up = M.cross(right, f);
    const d = M.length(M.sub(cam.eye, cam.target));
    const k = (2 * d * Math.tan((cam.fov * Math.PI) / 360)) / Math.max(this.canvas.clientHeight, 1);
    const move = M.add(M.scale(right, -dx * k), M.scale(up, dy * k));
    cam.eye = M.add(cam.eye, move);
    cam.target = M.add(cam.target, move);
    this.dirty = true;
  }

  zoom(factor) {
    const cam = this.state.camera;
    const o = M.toOrbit(M.sub(cam.eye, cam.target));
    const r = this.meshes.get(this.state.mesh).radius;
    const dist = M.clamp(o.distance * factor, 0.2 * r, 50 * r);
    cam.eye = M.add(cam.target, M.orbitPosition(o.azimuth, o.elevation, dist));
    this.dirty = true;
  }

  // Move light i on its sphere about the object: right = +azimuth, up = +elevation.
  moveLight(i, dAz, dEl) {
    const l = this.state.lights[i];
    const c = this.meshes.get(this.state.mesh).center;
    const o = M.toOrbit(M.sub(l.position, c));
    l.position = M.add(c, M.orbitPosition(o.azimuth + dAz, M.clamp(o.elevation + dEl, -89, 89), o.distance));
    this.dirty = true;
  }

  placeHandles() {
    const box = $("handles");
    const lights = this.state.lights;
    while (box.children.length > lights.length) box.lastChild.remove();
    while (box.children.length < lights.length) {
      const h = document.createElement("div");
      h.className = "handle";
      const i = box.children.length;
      h.title = `light ${i + 1}: drag to move it around the object`;
      h.addEventListener("pointerdown", (e) => this.startDrag(e, "light", i));
      box.appendChild(h);
    }
    const vp = this.viewProjection();
    const w = this.canvas.clientWidth;
    const h = this.canvas.clientHeight;
    lights.forEach((l, i) => {
      const el = box.children[i];
      const p = M.transformPoint(vp, l.position);
      el.hidden = p[3] <= 0;
      el.style.left = `${((p[0] / p[3]) * 0.5 + 0.5) * w}px`;
      el.style.top = `${(0.5 - (p[1] / p[3]) * 0.5) * h}px`;
      el.style.background = linearToHex(l.color);
      el.classList.toggle("selected", i === this.selected);
    });
  }

  startDrag(e, mode, light = this.selected) {
    e.preventDefault();
    e.stopPropagation();
    if (mode === "light") {
      this.selected = light;
      this.syncLightUI();
    }
    const target = e.currentTarget;
    target.setPointerCapture(e.pointerId);
    this.dragging = true;
    let x = e.clientX;
    let y = e.clientY;
    const move = (ev) => {
      const dx = ev.clientX - x;
      const dy = ev.clientY - y;
      x = ev.clientX;
      y = ev.clientY;
      if (mode === "orbit") this.orbitCamera(-0.4 * dx, 0.4 * dy);
      else if (mode === "pan") this.pan(dx, dy);
      else this.moveLight(this.selected, 0.5 * dx, -0.5 * dy);
    };
    const up = () => {
      this.dragging = false;
      this.live();
      target.removeEventListener("pointermove", move);
      target.removeEventListener("pointerup", up);
      target.removeEventListener("pointercancel", up);
      this.syncLightUI();
    };
    target.addEventListener("pointermove", move);
    target.addEventListener("pointerup", up);
    target.addEventListener("pointercancel", up);
  }

  // -- the panel ----------------------------------------------------------------------------
  buildUI() {
    const mat = this.mat;
    const info = mat.info;
    const select = $("mesh");
    for (const m of mat.meshes) {
      const o = document.createElement("option");
      o.value = m.name;
      o.textContent = m.name === "custom" ? `${m.label} (file)` : m.label;
      select.appendChild(o);
    }
    $("title").textContent = `${info.name}`;
    document.title = `${info.name} — btfquilt viewer`;
    $("info-name").textContent = `${info.name} (${info.bundle || ""}, ${info.form}, ${info.sample[0]}×${info.sample[1]} texels)`;
    $("info-directions").textContent = `${info.views} views × ${info.lights} lights`;
    $("info-ratio").textContent = info.ratio ? `${info.ratio}× (bundle ${mib(info.bundle_bytes)})` : "–";
    $("info-psnr").textContent = info.psnr != null ? `${info.psnr.toFixed(2)} dB` + (info.psnr_heldout != null ? ` (held-out lights ${info.psnr_heldout.toFixed(2)} dB)` : "") : "– (not in the manifest)";
    const q = info.quilting_map || { size: info.output, source: "" };
    $("info-qmap").textContent = `${q.size[0]}×${q.size[1]} texels (${q.source}${q.patch ? `, patch ${q.patch}` : ""})`;
    $("info-gpu").textContent = mib(this.gpuBytes);
    if (!mat.variants.raw) $("raw-sample").disabled = true;
    const dense = mat.variants.dense;
    $("dense-sample").disabled = !dense;
    $("dense-label").title = dense
      ? `the sample ${info.dense.path} itself, interpolated among the measured directions (${mib(dense.info.gpu_bytes_total)} uploaded on first use; no mips)`
      : (info.dense && info.dense.unavailable) || "no dense sample in this package";

    const c = this.canvas;
    c.addEventListener("contextmenu", (e) => e.preventDefault());
    c.addEventListener("pointerdown", (e) => {
      c.focus();
      if (e.button === 2 || (e.button === 0 && (e.ctrlKey || e.altKey))) this.startDrag(e, "light");
      else if (e.button === 1 || (e.button === 0 && e.shiftKey)) this.startDrag(e, "pan");
      else if (e.button === 0) this.startDrag(e, "orbit");
    });
    c.addEventListener("wheel", (e) => {
      e.preventDefault();
      this.live();
      this.zoom(Math.exp(M.clamp(e.deltaY, -500, 500) * 0.001));
    }, { passive: false });
    window.addEventListener("resize", () => (this.dirty = true));

    const on = (id, event, fn) => $(id).addEventListener(event, fn);
    on("mesh", "change", async (e) => {
      try {
        await this.setMesh(e.target.value);
      } catch (err) {
        showError(String(err.message || err));
      }
    });
    on("filter", "change", (e) => this.update({ filter: e.target.value }));
    on("tonemap", "change", (e) => this.update({ tonemap: e.target.value }));
    on("exposure", "input", (e) => this.update({ exposure: 2 ** Number(e.target.value) }));
    on("uv-scale", "input", (e) => this.update({ uvScale: Number(e.target.value) }));
    on("overlay-qmap", "change", (e) => this.update({ overlay: e.target.checked ? "quilting-map" : "none" }));
    on("overlay-seams", "change", (e) => this.update({ overlay: e.target.checked ? "seams" : "none" }));
    on("raw-sample", "change", (e) => this.update({ rawSample: e.target.checked }));
    on("dense-sample", "change", (e) => this.update({ dense: e.target.checked }));
    on("orbit-light", "change", (e) => this.update({ orbitLight: e.target.checked }));
    on("continuous", "change", (e) => this.update({ continuous: e.target.checked }));
    on("resolution", "change", (e) => this.update({ resolution: e.target.value }));
    on("light-add", "click", () => this.addLight());
    on("light-remove", "click", () => this.removeLight());
    on("light-intensity", "input", (e) => {
      this.state.lights[this.selected].intensity = 2 ** Number(e.target.value);
      this.syncLightUI();
      this.dirty = true;
    });
    on("light-color", "input", (e) => {
      this.state.lights[this.selected].color = hexToLinear(e.target.value);
      this.dirty = true;
    });
    on("reset-view", "click", () => {
      const m = this.meshes.get(this.state.mesh);
      this.state.camera = null;
      this.frame(m, m);
      this.dirty = true;
    });
    on("screenshot", "click", () => this.screenshot());
    on("panel-toggle", "click", () => this.update({ panel: !this.state.panel }));
    this.syncUI();
  }

  update(n) {
    this.setState(n).catch((e) => showError(String(e.message || e)));
  }

  addLight() {
    const s = this.state;
    if (s.lights.length >= this.maxLights) return;
    const l = s.lights[this.selected];
    const c = this.meshes.get(s.mesh).center;
    const o = M.toOrbit(M.sub(l.position, c));
    s.lights.push({ position: M.add(c, M.orbitPosition(o.azimuth + 120, 45, o.distance)), intensity: l.intensity, color: [1, 1, 1] });
    this.selected = s.lights.length - 1;
    this.syncUI();
    this.dirty = true;
  }

  removeLight() {
    const s = this.state;
    if (s.lights.length <= 1) return;
    s.lights.splice(this.selected, 1);
    this.selected = Math.min(this.selected, s.lights.length - 1);
    this.syncUI();
    this.dirty = true;
  }

  syncLightUI() {
    const s = this.state;
    const list = $("light-list");
    list.replaceChildren(
      ...s.lights.map((l, i) => {
        const b = document.createElement("button");
        b.type = "button";
        b.textContent = `light ${i + 1}`;
        b.className = i === this.selected ? "selected" : "";
        b.addEventListener("click", () => {
          this.selected = i;
          this.syncUI();
          this.dirty = true;
        });
        return b;
      }),
    );
    const l = s.lights[this.selected];
    $("light-intensity").value = Math.log2(Math.max(l.intensity, 1e-6));
    $("light-intensity-value").textContent = l.intensity.toFixed(2);
    $("light-color").value = linearToHex(l.color);
    $("light-add").disabled = s.lights.length >= this.maxLights;
    $("light-remove").disabled = s.lights.length <= 1;
  }

  syncUI() {
    if (!$("mesh").options.length) return; // before buildUI
    const s = this.state;
    $("mesh").value = s.mesh;
    $("filter").value = s.filter;
    $("tonemap").value = s.tonemap;
    $("exposure").value = Math.log2(Math.max(s.exposure, 1e-6));
    $("exposure-value").textContent = s.exposure.toFixed(2);
    $("uv-scale").value = s.uvScale[0];
    $("uv-scale-value").textContent = s.uvScale[0] === s.uvScale[1] ? `${s.uvScale[0]}` : `${s.uvScale[0]}, ${s.uvScale[1]}`;
    $("overlay-qmap").checked = s.overlay === "quilting-map";
    $("overlay-seams").checked = s.overlay === "seams";
    $("raw-sample").checked = s.rawSample;
    $("dense-sample").checked = s.dense;
    const info = this.mat.info;
    const c = info.components ? `, ${info.components[0]} of ${info.components[1]} components` : "";
    $("info-shown").textContent = s.dense ? "dense sample (uncompressed)" : `compressed (${info.form}${c})`;
    $("orbit-light").checked = s.orbitLight;
    $("continuous").checked = s.continuous;
    $("resolution").value = String(s.resolution);
    $("panel").classList.toggle("hidden", !s.panel);
    this.syncLightUI();
  }

  screenshot() {
    this.draw(); // toBlob reads the drawing buffer drawn in this task
    this.canvas.toBlob((blob) => {
      const a = document.createElement("a");
      a.href = URL.createObjectURL(blob);
      a.download = `${this.mat.info.name}-${this.state.mesh}.png`;
      document.body.appendChild(a);
      a.click();
      a.remove();
      setTimeout(() => URL.revokeObjectURL(a.href), 10000);
    }, "image/png");
  }
}

function showError(message) {
  $("error-message").textContent = message;
  $("error").hidden = false;
  document.title = "btfquilt viewer: error";
}

function toBase64(bytes) {
  let s = "";
  for (let i = 0; i < bytes.length; i += 0x8000) s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
  return btoa(s);
}

const viewer = new Viewer($("view"));
const ready = viewer.init().catch((e) => {
  const message = String((e && e.message) || e);
  showError(message);
  throw new Error(message);
});
ready.catch(() => {}); // reported on the page; a test that awaits it still sees the rejection

window.btfquilt = {
  ready,
  stats: viewer.stats,
  get info() {
    return viewer.mat ? viewer.mat.info : null;
  },
  setState: (s) => viewer.setState(s),
  getState: () => viewer.getState(),
  renderOnce: () => {
    viewer.draw();
  },
  // {width, height, data}: RGBA bytes, top row first, base64.
  readPixels: () => {
    const { width, height, data } = viewer.readPixels();
    return { width, height, data: toBase64(data) };
  },
  // Frame times (ms) at `scale` of the canvas's resolution, each waited for.
  timeFrames: (n, scale = 1) => viewer.timeFrames(n, scale),
  shaderSources: () => ({ ...viewer.sources }),
  gpuInfo: () => {
    const gl = viewer.gl;
    const ext = gl.getExtension("WEBGL_debug_renderer_info");
    return { version: gl.getParameter(gl.VERSION), renderer: ext ? gl.getParameter(ext.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER) };
  },
};
