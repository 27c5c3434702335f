// Drawing in WebGL2: the context, the material's forms (a program with its textures) and
// meshes, the environment (its table, its background), and one frame as
// btfquilt.render.renderer.Renderer draws it for the same camera, lights, environment and
// settings.
import * as M from "./math.js";
import { check } from "./check.js";
import { environmentFrame } from "./environment.js";
import { shaderSource } from "./glsl.js";
import { activeUniforms, createMesh, finishProgram, setUniform, startProgram, uploadBackground, uploadTexture, uploadVolume } from "./gl.js";

// The settings' names and their values in the shaders' uniforms.
export const FILTERS = { nearest: 0, bilinear: 1, full: 2 };
export const TONEMAPS = { clip: 0, reinhard: 1, aces: 2 };
export const OVERLAYS = { none: 0, "quilting-map": 1, seams: 2 };
export const OUTPUTS = { display: 0, linear: 1, st: 2, view: 3, light: 4, env: 5 };
const BACKGROUND = [0.06, 0.06, 0.07]; // the renderer's default
// Automatic resolution: while the view moves, frames are drawn at the largest of these scales
// (of the canvas's pixels per side) that keeps a frame near FRAME_TARGET_MS.
const SCALES = [1, 0.7, 0.5, 0.35, 0.25];
const FRAME_TARGET_MS = 50;
// The probe (linear radiance, for the automatic exposure and the empty-frame check): this many
// pixels across, the canvas's aspect.
const PROBE_WIDTH = 160;
// A mesh is flat (a plane facing +y) when its height is below this fraction of its radius.
const FLAT = 1e-3;

export class Renderer {
  constructor(canvas, onContextLost) {
    const gl = canvas.getContext("webgl2", {
      antialias: false, // the renderer draws without multisampling
      alpha: false,
      depth: true,
      stencil: false,
      preserveDrawingBuffer: false,
      powerPreference: "high-performance",
    });
    if (!gl) throw new Error("WebGL2 is not available in this browser (or it is disabled)");
    // generateMipmap on RGBA16F needs it (a colour-renderable format).
    if (!gl.getExtension("EXT_color_buffer_float")) {
      throw new Error("this browser's WebGL2 lacks EXT_color_buffer_float (mipmaps of half floats)");
    }
    canvas.addEventListener("webglcontextlost", (e) => {
      e.preventDefault();
      onContextLost();
    });
    this.gl = gl;
    this.canvas = canvas;
    this.forms = {}; // main (compressed), dense
    this.meshes = new Map(); // name -> {vao, count, bytes, center, radius}
    this.uploaded = new Map(); // package file -> texture: forms and variants share files
    this.gpuBytes = 0;
    this.autoScale = 1;
    this.drawnScale = 1;
    this.shiftX = 0; // the view's centre moved by this in normalized device x (the panel's room)
    this.env = null; // the environment lighting: {texture, offset, scale}; null: none
    this.envNone = uploadVolume(gl, new Uint8Array(4), 1, 1, 1); // bound to u_env when there is none
    this.backgroundMap = null; // the background's texture
  }

  // The environment's table (environment.js's buildTable) on the GPU; null: none.
  setEnvironment(table) {
    const gl = this.gl;
    if (this.env) {
      gl.deleteTexture(this.env.texture);
      this.gpuBytes -= this.env.bytes;
    }
    this.env = null;
    if (!table) return;
    const t = uploadVolume(gl, table.atlas, table.width, table.height, table.depth);
    this.env = { texture: t.texture, bytes: t.bytes, offset: table.offset, scale: table.scale };
    this.gpuBytes += t.bytes;
  }

  // The background's map: {cols, rows, radiance} times `intensity`.
  setBackground(map, intensity) {
    const scaled = new Float32Array(map.radiance.length);
    for (let i = 0; i < scaled.length; ++i) scaled[i] = map.radiance[i] * intensity;
    this.backgroundMap = uploadBackground(this.gl, scaled, map.cols, map.rows, this.backgroundMap);
  }

  // The background's program (background.vert, .frag: no defines), compiled on first use.
  backgroundProgram() {
    if (!this.background) {
      const g = this.glsl;
      const vs = shaderSource("background.vert", {}, g.prelude, this.library);
      const fs = shaderSource("background.frag", {}, g.prelude, this.library);
      const program = finishProgram(this.gl, startProgram(this.gl, vs, fs));
      this.background = { program, uniforms: activeUniforms(this.gl, program), vao: this.gl.createVertexArray() };
    }
    return this.background;
  }

  // The manifest's shader files, raw-sample variant and light count.
  setMaterial(mat) {
    this.glsl = mat.glsl;
    this.rawVariant = mat.variants.raw;
    this.maxLights = mat.max_lights;
  }

  // Compile and link a program of the material's shader files with `defines` (not waited for).
  startForm(library, defines) {
    this.library = library;
    const g = this.glsl;
    const sources = {
      vertex: shaderSource(g.vertex, defines, g.prelude, library),
      fragment: shaderSource(g.fragment, defines, g.prelude, library),
    };
    return { ...startProgram(this.gl, sources.vertex, sources.fragment), sources };
  }

  // The program of startForm, once linked (compile and link errors thrown here).
  linkProgram(pending) {
    return finishProgram(this.gl, pending);
  }

  // Form `name`: its program, its textures on fixed units (their sampler uniforms set), the
  // uniform values of the package, and its raw-sample variant (textures and uniforms).
  addForm(name, program, spec, textures, rawTextures) {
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
    textures.forEach(([n, t, buf], unit) => {
      form.units.set(n, unit);
      form.textures.set(n, upload(t, buf));
    });
    for (const [n, t, buf] of rawTextures) form.rawTextures.set(n, upload(t, buf));
    form.envUnit = textures.length; // the environment's table after the material's textures
    gl.useProgram(program);
    for (const [n, unit] of form.units) setUniform(gl, form.uniforms, n, unit);
    setUniform(gl, form.uniforms, "u_env", form.envUnit);
    this.forms[name] = form;
    return form;
  }

  // A package mesh ({spec, v, i}) on the GPU, with its bounds (lo, hi), their centre and
  // radius, whether it is flat (a plane facing +y: every normal up, no height), and its
  // vertices kept for lightsReach.
  addMesh(name, { spec, v, i }) {
    const m = createMesh(this.gl, this.forms.main.program, spec, v, i); // attributes: fixed locations
    const [lo, hi] = spec.bounds;
    m.lo = lo.slice();
    m.hi = hi.slice();
    m.center = M.scale(M.add(lo, hi), 0.5);
    m.radius = Math.max(M.length(M.sub(hi, lo)) / 2, 1e-6);
    m.stride = spec.stride / 4;
    m.vertexCount = spec.vertex_count;
    m.vertices = new Float32Array(v instanceof ArrayBuffer ? v : v.buffer, v.byteOffset || 0, m.vertexCount * m.stride);
    m.positionAt = spec.attributes.a_position.offset / 4;
    m.normalAt = spec.attributes.a_normal.offset / 4;
    let up = hi[1] - lo[1] < FLAT * m.radius;
    for (let k = 0; up && k < m.vertexCount; ++k) up = m.vertices[k * m.stride + m.normalAt + 1] > 0.99;
    m.flat = up;
    this.meshes.set(name, m);
    this.gpuBytes += m.bytes;
    return m;
  }

  checkNoError(what) {
    const err = this.gl.getError();
    check(err === this.gl.NO_ERROR, `WebGL error 0x${err.toString(16)} ${what}`);
  }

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

  // The camera's view and projection; the projection's centre moved by shiftX (a lens shift:
  // the view's centre lands in the middle of the canvas's part that the panel leaves free).
  viewProjection(cam) {
    const aspect = this.canvas.width / this.canvas.height;
    const p = M.perspective(cam.fov, aspect, cam.near, cam.far);
    p[8] -= this.shiftX; // x_clip += shiftX * w_clip, w_clip = -z_eye
    return M.multiply(p, M.lookAt(cam.eye, cam.target, cam.up));
  }

  // Whether the environment lights the frame of state `s`: one is set and the compressed form
  // is shown (the dense sample has no light coefficients: point lights and the fill only).
  envLights(s) {
    return Boolean(this.env) && s.env !== "none" && !s.dense;
  }

  // One frame of state `s` at `scale` of the canvas's resolution.
  draw(s, scale = 1) {
    this.resize(scale);
    this.drawnScale = scale;
    this.gl.bindFramebuffer(this.gl.FRAMEBUFFER, null);
    this.drawFrame(s, this.canvas.width, this.canvas.height, OUTPUTS[s.output], this.envLights(s) ? 0 : s.fill);
  }

  // What the automatic exposure and the empty-frame check need of the frame of state `s`:
  // its linear radiance with fill `fill`, at PROBE_WIDTH pixels across. {covered: pixels the
  // mesh covers, lit: their luminances (mean of R, G, B) above 0, total: pixels}.
  probe(s, fill) {
    const gl = this.gl;
    const w = PROBE_WIDTH;
    const h = Math.max(1, Math.round((w * this.canvas.height) / this.canvas.width));
    if (!this.probeTarget || this.probeTarget.w !== w || this.probeTarget.h !== h) this.makeProbeTarget(w, h);
    gl.bindFramebuffer(gl.FRAMEBUFFER, this.probeTarget.fbo);
    this.drawFrame(s, w, h, OUTPUTS.linear, fill);
    const px = new Float32Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.FLOAT, px);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    let covered = 0;
    const lit = [];
    for (let k = 0; k < w * h; ++k) {
      if (px[4 * k + 3] <= 0) continue;
      covered += 1;
      const y = (px[4 * k] + px[4 * k + 1] + px[4 * k + 2]) / 3;
      if (y > 0) lit.push(y);
    }
    return { covered, lit, total: w * h };
  }

  makeProbeTarget(w, h) {
    const gl = this.gl;
    if (this.probeTarget) {
      gl.deleteFramebuffer(this.probeTarget.fbo);
      gl.deleteRenderbuffer(this.probeTarget.color);
      gl.deleteRenderbuffer(this.probeTarget.depth);
    }
    const buffer = (format) => {
      const b = gl.createRenderbuffer();
      gl.bindRenderbuffer(gl.RENDERBUFFER, b);
      gl.renderbufferStorage(gl.RENDERBUFFER, format, w, h);
      return b;
    };
    const color = buffer(gl.RGBA32F); // renderable with EXT_color_buffer_float
    const depth = buffer(gl.DEPTH_COMPONENT24);
    const fbo = gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
    gl.framebufferRenderbuffer(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.RENDERBUFFER, color);
    gl.framebufferRenderbuffer(gl.FRAMEBUFFER, gl.DEPTH_ATTACHMENT, gl.RENDERBUFFER, depth);
    check(gl.checkFramebufferStatus(gl.FRAMEBUFFER) === gl.FRAMEBUFFER_COMPLETE, "the probe's framebuffer (RGBA32F) is incomplete");
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    this.probeTarget = { fbo, color, depth, w, h };
  }

  // The environment behind the object (background.frag), as Renderer._draw_background.
  drawBackground(s, vp) {
    const gl = this.gl;
    const bg = this.backgroundProgram();
    const u = (name, value) => setUniform(gl, bg.uniforms, name, value);
    gl.useProgram(bg.program);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, this.backgroundMap);
    u("u_env_map", 0);
    u("u_inv_view_proj", M.invert(vp));
    u("u_env_frame", environmentFrame(s.envRotation));
    u("u_exposure", s.exposure);
    u("u_tonemap", TONEMAPS[s.tonemap]);
    gl.disable(gl.DEPTH_TEST);
    gl.disable(gl.CULL_FACE);
    gl.bindVertexArray(bg.vao);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    gl.bindVertexArray(null);
  }

  // State `s` drawn into the bound framebuffer, w x h pixels, with shader output `output` and
  // fill `fill`: a light below a point's horizon is replaced there by one from the camera's
  // direction giving `fill` times the irradiance it gives at the mesh's centre.
  drawFrame(s, w, h, output, fill) {
    const gl = this.gl;
    const form = s.dense ? this.forms.dense : this.forms.main;
    const u = (name, value) => setUniform(gl, form.uniforms, name, value);
    const display = output === OUTPUTS.display;
    const behind = display && s.background && this.env && s.env !== "none" && this.backgroundMap;
    gl.viewport(0, 0, w, h);
    if (behind) gl.clearColor(0, 0, 0, 1);
    else if (display) gl.clearColor(BACKGROUND[0], BACKGROUND[1], BACKGROUND[2], 1);
    else gl.clearColor(0, 0, 0, 0);
    gl.clearDepth(1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    const vp = this.viewProjection(s.camera);
    if (behind) this.drawBackground(s, vp);
    gl.enable(gl.DEPTH_TEST);
    gl.enable(gl.CULL_FACE); // as the headless renderer: back faces are never shaded
    gl.useProgram(form.program);
    const raw = s.rawSample && this.rawVariant;
    const variant = raw && form.raw;
    for (const [name, value] of Object.entries(form.values)) {
      const v = variant && name in variant.uniforms ? variant.uniforms[name] : value;
      u(name, v.data);
    }
    u("u_model", M.identity());
    u("u_view_proj", vp);
    u("u_normal_matrix", [1, 0, 0, 0, 1, 0, 0, 0, 1]);
    u("u_camera", s.camera.eye);
    const m = this.meshes.get(s.mesh);
    const pos = new Array(3 * this.maxLights).fill(0);
    const col = new Array(3 * this.maxLights).fill(0);
    const fillCol = new Array(3 * this.maxLights).fill(0);
    s.lights.forEach((l, i) => {
      const d = M.sub(l.position, m.center);
      const atCenter = fill / Math.max(M.dot(d, d), 1e-12);
      for (let k = 0; k < 3; ++k) {
        pos[3 * i + k] = l.position[k];
        col[3 * i + k] = Math.fround(l.color[k]) * l.intensity;
        fillCol[3 * i + k] = col[3 * i + k] * atCenter;
      }
    });
    u("u_light_pos", pos);
    u("u_light_color", col);
    u("u_fill_color", fillCol);
    u("u_light_count", s.lights.length);
    const f = raw ? raw.uv_scale : [1, 1];
    u("u_uv_scale", [s.uvScale[0] * f[0], s.uvScale[1] * f[1]]);
    u("u_exposure", s.exposure);
    u("u_tonemap", TONEMAPS[s.tonemap]);
    u("u_filter", FILTERS[s.filter]);
    u("u_overlay", OVERLAYS[s.overlay]);
    u("u_output", output);
    const env = this.envLights(s) ? this.env : null;
    u("u_env_on", env ? 1 : 0);
    u("u_env_frame", environmentFrame(s.envRotation));
    if (env) {
      // The table is made at intensity 1: the environment's light is linear in its radiance.
      u("u_env_offset", Array.from(env.offset, (x) => x * s.envIntensity));
      u("u_env_scale", Array.from(env.scale, (x) => x * s.envIntensity));
    }
    for (const [name, unit] of form.units) {
      const t = (variant && form.rawTextures.get(name)) || form.textures.get(name);
      gl.activeTexture(gl.TEXTURE0 + unit);
      gl.bindTexture(t.target, t.texture);
    }
    gl.activeTexture(gl.TEXTURE0 + form.envUnit);
    gl.bindTexture(gl.TEXTURE_3D, (env || this.envNone).texture);
    gl.bindVertexArray(m.vao);
    gl.drawElements(gl.TRIANGLES, m.count, gl.UNSIGNED_INT, 0);
    gl.bindVertexArray(null);
  }

  // RGBA bytes of the frame drawn in this task, top row first.
  readPixels() {
    const gl = this.gl;
    const w = this.canvas.width;
    const h = this.canvas.height;
    const px = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
    const out = new Uint8Array(w * h * 4);
    for (let r = 0; r < h; ++r) out.set(px.subarray((h - 1 - r) * w * 4, (h - r) * w * 4), r * w * 4);
    return { width: w, height: h, data: out };
  }

  // Wait for the frame: a 1-pixel read.
  waitForFrame() {
    this.gl.readPixels(0, 0, 1, 1, this.gl.RGBA, this.gl.UNSIGNED_BYTE, new Uint8Array(4));
  }

  // Learn the cost of a pixel from a frame of `ms` at the drawing buffer's size, and so the
  // automatic scale.
  learnFrameCost(ms) {
    const perPixel = ms / (this.canvas.width * this.canvas.height);
    this.perPixel = this.perPixel === undefined ? perPixel : 0.6 * this.perPixel + 0.4 * perPixel;
    const full = this.canvas.clientWidth * this.canvas.clientHeight * (window.devicePixelRatio || 1) ** 2;
    const ideal = Math.sqrt(FRAME_TARGET_MS / Math.max(this.perPixel * full, 1e-9));
    this.autoScale = SCALES.find((x) => x <= ideal) || SCALES[SCALES.length - 1];
    this.frameMs = ms;
    return ms;
  }

  gpuInfo() {
    const gl = this.gl;
    const ext = gl.getExtension("WEBGL_debug_renderer_info");
    return { version: gl.getParameter(gl.VERSION), renderer: ext ? gl.getParameter(ext.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER) };
  }
}

// At most this many vertices are looked at by lightsReach.
const REACH_SAMPLE = 20000;

// Whether some light is above the horizon of some vertex of mesh m that faces the camera at
// `eye` (as btfquilt.render.exposure.lights_below_horizon judges it; on a sample of the
// vertices of a large mesh).
export function lightsReach(m, eye, lights) {
  const f = m.vertices;
  const step = Math.max(1, Math.floor(m.vertexCount / REACH_SAMPLE));
  for (let k = 0; k < m.vertexCount; k += step) {
    const p = k * m.stride + m.positionAt;
    const n = k * m.stride + m.normalAt;
    const facing = (q) => f[n] * (q[0] - f[p]) + f[n + 1] * (q[1] - f[p + 1]) + f[n + 2] * (q[2] - f[p + 2]) > 0;
    if (facing(eye) && lights.some((l) => facing(l.position))) return true;
  }
  return false;
}
