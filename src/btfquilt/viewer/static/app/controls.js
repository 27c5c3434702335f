// Input: the orbit camera (drag, shift-drag to pan, wheel, arrows), dragging lights about the
// object, the keyboard's shortcuts, the panel's inputs and toggles, and mesh files dropped on
// the page. The motions are functions of the state within the mesh's limits (viewLimits);
// Controls binds them to the page's events and tells the viewer what changed.
import * as M from "./math.js";
import { hexToLinear } from "./color.js";
import { $, showError } from "./ui.js";

const ORBIT_LIGHT_DEG_PER_S = 45;
// Above a flat mesh (the plane) the camera looks down at least this much, and the lights stand
// at least this high over its horizon, in degrees: a grazing view still shows the surface.
const MIN_CAMERA_ELEVATION_FLAT = 5;
const MIN_LIGHT_ELEVATION_FLAT = 2;
// Keyboard steps: degrees per arrow press, zoom factor per +/-, exposure stops per [ / ].
const KEY_DEGREES = 5;
const KEY_ZOOM = 1.15;
const KEY_STOPS = 1 / 3;

// Where the camera and the lights may go about mesh m (from renderer.addMesh: lo, hi, center,
// radius, flat): over a flat mesh both stay above its surface; a solid one is seen and lit from
// anywhere. Distances are the camera's from its target.
export function viewLimits(m) {
  const flat = Boolean(m.flat);
  return {
    mesh: m,
    elevation: [flat ? MIN_CAMERA_ELEVATION_FLAT : -89, 89],
    lightElevation: [flat ? MIN_LIGHT_ELEVATION_FLAT : -89, 89],
    distance: [0.2 * m.radius, 10 * m.radius],
  };
}

// The camera's target kept on the mesh: within a flat mesh's rectangle (on its surface), within
// a solid mesh's bounding sphere.
function clampTarget(target, lim) {
  const m = lim.mesh;
  if (m.flat) return [M.clamp(target[0], m.lo[0], m.hi[0]), m.center[1], M.clamp(target[2], m.lo[2], m.hi[2])];
  const off = M.sub(target, m.center);
  const d = M.length(off);
  return d <= m.radius ? target : M.add(m.center, M.scale(off, m.radius / d));
}

// Camera `cam` moved into the limits: the target on the mesh, the elevation and the distance
// within their ranges (a camera inside them is left as it is).
export function limitCamera(cam, lim) {
  const target = clampTarget(cam.target, lim);
  const o = M.toOrbit(M.sub(cam.eye, cam.target));
  const el = M.clamp(o.elevation, ...lim.elevation);
  const dist = M.clamp(o.distance, ...lim.distance);
  if (target.every((x, k) => x === cam.target[k]) && el === o.elevation && dist === o.distance) return;
  cam.target = target;
  cam.eye = M.add(target, M.orbitPosition(o.azimuth, el, dist));
}

export function orbitCamera(cam, dAz, dEl, lim) {
  const o = M.toOrbit(M.sub(cam.eye, cam.target));
  const el = M.clamp(o.elevation + dEl, ...lim.elevation);
  cam.eye = M.add(cam.target, M.orbitPosition(o.azimuth + dAz, el, o.distance));
}

// Move the camera and its target by (dx, dy) pixels of a view heightPx high: in the view plane
// about a solid mesh, along a flat one's surface (screen up is away from the camera there).
export function panCamera(cam, dx, dy, heightPx, lim) {
  const f = M.normalize(M.sub(cam.target, cam.eye));
  const right = M.normalize(M.cross(f, cam.up));
  let up = M.cross(right, f);
  if (lim.mesh.flat) {
    const level = [up[0], 0, up[2]];
    up = M.length(level) > 1e-6 ? M.normalize(level) : M.normalize([f[0], 0, f[2]]);
  }
  const d = M.length(M.sub(cam.eye, cam.target));
  const k = (2 * d * Math.tan((cam.fov * Math.PI) / 360)) / Math.max(heightPx, 1);
  const target = clampTarget(M.add(cam.target, M.add(M.scale(right, -dx * k), M.scale(up, dy * k))), lim);
  cam.eye = M.add(cam.eye, M.sub(target, cam.target));
  cam.target = target;
}

// Distance to the target times `factor`, within the limits.
export function zoomCamera(cam, factor, lim) {
  const o = M.toOrbit(M.sub(cam.eye, cam.target));
  const dist = M.clamp(o.distance * factor, ...lim.distance);
  cam.eye = M.add(cam.target, M.orbitPosition(o.azimuth, o.elevation, dist));
}

// Move a light on its sphere about the mesh's centre: right = +azimuth, up = +elevation, the
// elevation within the limits.
export function moveLight(light, dAz, dEl, lim) {
  const center = lim.mesh.center;
  const o = M.toOrbit(M.sub(light.position, center));
  const el = M.clamp(o.elevation + dEl, ...lim.lightElevation);
  light.position = M.add(center, M.orbitPosition(o.azimuth + dAz, el, o.distance));
}

// Orbit light: turn the lights about the vertical through `center` for `seconds`.
export function orbitLights(lights, center, seconds) {
  const deg = ORBIT_LIGHT_DEG_PER_S * seconds;
  for (const l of lights) {
    const o = M.toOrbit(M.sub(l.position, center));
    l.position = M.add(center, M.orbitPosition(o.azimuth + deg, o.elevation, o.distance));
  }
}

// Frame mesh m in a view of aspect `aspect` (width / height of the canvas's part that the
// panel leaves free): its bounding sphere fills 1/1.1 of the narrower field of view. The camera
// keeps its angles, the lights their angles about the object.
export function frameMesh(s, m, previous, aspect = 1.5) {
  const units = m.radius > 20 || m.radius < 0.05 ? m.radius : 1;
  const old = s.camera ? M.toOrbit(M.sub(s.camera.eye, s.camera.target)) : { azimuth: 20, elevation: 40 };
  const half = Math.min(20, Math.atan(Math.tan((20 * Math.PI) / 180) * aspect) * (180 / Math.PI)); // fov 40
  const dist = (1.1 * m.radius) / Math.sin((half * Math.PI) / 180);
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

// A white light 120 degrees round from the selected one, which it then becomes.
function addLight(s, center, maxLights) {
  if (s.lights.length >= maxLights) return;
  const l = s.lights[s.selectedLight];
  const o = M.toOrbit(M.sub(l.position, center));
  s.lights.push({ position: M.add(center, M.orbitPosition(o.azimuth + 120, 45, o.distance)), intensity: l.intensity, color: [1, 1, 1] });
  s.selectedLight = s.lights.length - 1;
}

function removeLight(s) {
  if (s.lights.length <= 1) return;
  s.lights.splice(s.selectedLight, 1);
  s.selectedLight = Math.min(s.selectedLight, s.lights.length - 1);
}

const toggle = (key, on) => (c) => c.viewer.update({ [key]: c.viewer.state[key] === on ? (on === true ? false : "none") : on });

// The keyboard's shortcuts, in the order the help lists them: [keys as shown, what they do,
// the KeyboardEvent.key values, action(controls, event)].
export const SHORTCUTS = [
  ["?", "show or hide this help (Esc hides it)", ["?"], (c) => c.viewer.toggleHelp()],
  ["← →", "orbit the camera about the object", ["ArrowLeft", "ArrowRight"], (c, e) => c.arrow(e)],
  ["↑ ↓", "the camera up, down", ["ArrowUp", "ArrowDown"], (c, e) => c.arrow(e)],
  ["shift + arrows", "move the selected light", [], null],
  ["+ −", "zoom in, out", ["+", "=", "-", "_"], (c, e) => c.zoom(e.key === "+" || e.key === "=" ? 1 / KEY_ZOOM : KEY_ZOOM)],
  ["f", "frame the object in the window's free part", ["f"], (c) => c.viewer.frame()],
  ["r", "reset the view", ["r"], (c) => c.viewer.resetView()],
  ["l, shift + l", "add a light, remove the selected one", ["l", "L"], (c, e) => (e.key === "l" ? c.addLight() : c.removeLight())],
  ["1 2 3 4", "select a light", ["1", "2", "3", "4"], (c, e) => c.selectLight(Number(e.key) - 1)],
  ["e", "exposure: automatic on, off", ["e"], (c) => c.viewer.update({ exposureAuto: !c.viewer.state.exposureAuto })],
  ["[ ]", "exposure down, up a third of a stop", ["[", "]"], (c, e) => c.viewer.update({ exposure: c.viewer.state.exposure * 2 ** (e.key === "]" ? KEY_STOPS : -KEY_STOPS) })],
  ["b", "the environment behind the object", ["b"], (c) => c.viewer.update({ background: !c.viewer.state.background })],
  ["s", "seam map", ["s"], toggle("overlay", "seams")],
  ["q", "Quilting Map (false colour)", ["q"], toggle("overlay", "quilting-map")],
  ["t", "raw sample tiled (no synthesis)", ["t"], (c) => c.toggleIf("raw-sample", "rawSample")],
  ["d", "dense sample (uncompressed)", ["d"], (c) => c.toggleIf("dense-sample", "dense")],
  ["m", "next mesh", ["m"], (c) => c.nextMesh()],
  ["o", "orbit light", ["o"], toggle("orbitLight", true)],
  ["p, h", "show or hide the panel", ["p", "h"], toggle("panel", true)],
];

// Dropped files that are environment maps (the rest are meshes).
const ENV_FILE = /\.(hdr|pic|exr)$/i;

// Inputs that take keys themselves: a select's letters pick an option; a slider's arrows move it.
const TAKES_LETTERS = "select, textarea, input[type=text], input[type=number], input[type=search]";
const TAKES_ARROWS = "input[type=range]";

export class Controls {
  // viewer: its state, canvas, mat, maxLights, currentMesh(), limits(), cameraMoved(), dirty,
  // live(), update(), setMesh(), syncUI(), syncLightUI(), screenshot(), frame(), resetView(),
  // toggleHelp(), dismiss(), openMeshFile(), notice().
  constructor(viewer) {
    this.viewer = viewer;
    this.dragging = false;
    this.keys = new Map();
    for (const [, , keys, action] of SHORTCUTS) for (const k of keys) this.keys.set(k, action);
    this.bindCanvas();
    this.bindPanel();
    this.bindKeys();
    this.bindDrop();
  }

  bindCanvas() {
    const v = this.viewer;
    const c = v.canvas;
    c.addEventListener("contextmenu", (e) => e.preventDefault());
    c.addEventListener("pointerdown", (e) => {
      c.focus();
      if (e.button === 2 || (e.button === 0 && (e.ctrlKey || e.altKey))) this.startDrag(e, "light");
      else if (e.button === 1 || (e.button === 0 && e.shiftKey)) this.startDrag(e, "pan");
      else if (e.button === 0) this.startDrag(e, "orbit");
    });
    c.addEventListener("wheel", (e) => {
      e.preventDefault();
      v.live();
      this.zoom(Math.exp(M.clamp(e.deltaY, -500, 500) * 0.001));
    }, { passive: false });
    window.addEventListener("resize", () => (v.dirty = true));
  }

  bindPanel() {
    const v = this.viewer;
    const on = (id, event, fn) => $(id).addEventListener(event, fn);
    const changed = () => (v.dirty = true);
    on("mesh", "change", async (e) => {
      try {
        await v.setMesh(e.target.value);
      } catch (err) {
        showError(String(err.message || err));
      }
    });
    on("filter", "change", (e) => v.update({ filter: e.target.value }));
    on("tonemap", "change", (e) => v.update({ tonemap: e.target.value }));
    on("exposure", "input", (e) => v.update({ exposure: 2 ** Number(e.target.value) }));
    on("exposure-auto", "change", (e) => v.update({ exposureAuto: e.target.checked }));
    on("fill", "input", (e) => v.update({ fill: Number(e.target.value) }));
    on("uv-scale", "input", (e) => v.update({ uvScale: Number(e.target.value) }));
    on("overlay-qmap", "change", (e) => v.update({ overlay: e.target.checked ? "quilting-map" : "none" }));
    on("overlay-seams", "change", (e) => v.update({ overlay: e.target.checked ? "seams" : "none" }));
    on("raw-sample", "change", (e) => v.update({ rawSample: e.target.checked }));
    on("dense-sample", "change", (e) => v.update({ dense: e.target.checked }));
    on("orbit-light", "change", (e) => v.update({ orbitLight: e.target.checked }));
    on("env", "change", (e) => v.update({ env: e.target.value }));
    on("env-rotation", "input", (e) => v.update({ envRotation: Number(e.target.value) }));
    on("env-intensity", "input", (e) => v.update({ envIntensity: 2 ** Number(e.target.value) }));
    on("env-background", "change", (e) => v.update({ background: e.target.checked }));
    on("env-open", "click", () => $("env-file").click());
    on("env-file", "change", (e) => {
      const file = e.target.files[0];
      e.target.value = "";
      if (file) v.openEnvironmentFile(file);
    });
    on("continuous", "change", (e) => v.update({ continuous: e.target.checked }));
    on("resolution", "change", (e) => v.update({ resolution: e.target.value }));
    on("light-add", "click", () => this.addLight());
    on("light-remove", "click", () => this.removeLight());
    on("light-intensity", "input", (e) => {
      v.state.lights[v.state.selectedLight].intensity = 2 ** Number(e.target.value);
      v.syncLightUI();
      changed();
    });
    on("light-color", "input", (e) => {
      v.state.lights[v.state.selectedLight].color = hexToLinear(e.target.value);
      changed();
    });
    on("reset-view", "click", () => v.resetView());
    on("screenshot", "click", () => v.screenshot());
    on("panel-toggle", "click", () => v.update({ panel: !v.state.panel }));
    on("help-toggle", "click", () => v.toggleHelp());
    on("help", "click", () => v.toggleHelp(false));
    on("error-close", "click", () => v.dismiss());
    on("mesh-open", "click", () => $("mesh-file").click());
    on("mesh-file", "change", (e) => {
      const file = e.target.files[0];
      e.target.value = "";
      if (file) v.openMeshFile(file);
    });
  }

  bindKeys() {
    window.addEventListener("keydown", (e) => {
      if (e.ctrlKey || e.metaKey || e.altKey) return; // the browser's own shortcuts
      if (e.key === "Escape") {
        this.viewer.toggleHelp(false);
        this.viewer.dismiss();
        return;
      }
      const t = e.target instanceof Element ? e.target : null;
      if (t && e.key !== "?" && (t.matches(TAKES_LETTERS) || (t.matches(TAKES_ARROWS) && e.key.startsWith("Arrow")))) return;
      const action = this.keys.get(e.key);
      if (!action) return;
      e.preventDefault();
      action(this, e);
    });
  }

  // Mesh files dropped anywhere on the page.
  bindDrop() {
    const v = this.viewer;
    const body = document.body;
    const files = (e) => e.dataTransfer && Array.from(e.dataTransfer.types || []).includes("Files");
    const over = (e) => {
      if (!files(e)) return;
      e.preventDefault();
      e.dataTransfer.dropEffect = "copy";
      body.classList.add("dropping");
    };
    window.addEventListener("dragenter", over);
    window.addEventListener("dragover", over);
    window.addEventListener("dragleave", (e) => {
      if (!e.relatedTarget) body.classList.remove("dropping");
    });
    window.addEventListener("drop", (e) => {
      e.preventDefault();
      body.classList.remove("dropping");
      const list = e.dataTransfer ? e.dataTransfer.files : null;
      if (!list || !list.length) return;
      if (ENV_FILE.test(list[0].name)) v.openEnvironmentFile(list[0]);
      else v.openMeshFile(list[0]);
    });
  }

  // -- actions of the keys and buttons --------------------------------------------------------
  arrow(e) {
    const v = this.viewer;
    const d = KEY_DEGREES;
    const [dAz, dEl] = { ArrowLeft: [d, 0], ArrowRight: [-d, 0], ArrowUp: [0, d], ArrowDown: [0, -d] }[e.key];
    const s = v.state;
    if (e.shiftKey) {
      moveLight(s.lights[s.selectedLight], -dAz, dEl, v.limits());
      v.syncLightUI();
      v.dirty = true;
    } else {
      orbitCamera(s.camera, dAz, dEl, v.limits());
      v.cameraMoved();
    }
    v.live();
  }

  zoom(factor) {
    const v = this.viewer;
    zoomCamera(v.state.camera, factor, v.limits());
    v.cameraMoved();
  }

  addLight() {
    const v = this.viewer;
    if (v.state.lights.length >= v.maxLights) v.notice(`at most ${v.maxLights} lights`);
    addLight(v.state, v.currentMesh().center, v.maxLights);
    v.syncUI();
    v.dirty = true;
  }

  removeLight() {
    const v = this.viewer;
    removeLight(v.state);
    v.syncUI();
    v.dirty = true;
  }

  selectLight(i) {
    const v = this.viewer;
    if (i >= v.state.lights.length) return;
    v.state.selectedLight = i;
    v.syncUI();
    v.dirty = true;
  }

  // Toggle a boolean state key where its panel checkbox is enabled, else say why not.
  toggleIf(inputId, key) {
    const v = this.viewer;
    const input = $(inputId);
    if (input.disabled) v.notice(input.closest("label").title || `${input.closest("label").textContent.trim()}: not in this package`);
    else v.update({ [key]: !v.state[key] });
  }

  nextMesh() {
    const v = this.viewer;
    const names = Array.from($("mesh").options, (o) => o.value);
    const next = names[(names.indexOf(v.state.mesh) + 1) % names.length];
    v.setMesh(next).then(() => v.syncUI(), (err) => showError(String(err.message || err)));
  }

  // A drag from pointer event e: "orbit", "pan" or "light" (that light becomes the selected one).
  startDrag(e, mode, light = this.viewer.state.selectedLight) {
    const v = this.viewer;
    e.preventDefault();
    e.stopPropagation();
    if (mode === "light") {
      v.state.selectedLight = light;
      v.syncLightUI();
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
      const s = v.state;
      const lim = v.limits();
      if (mode === "light") {
        moveLight(s.lights[s.selectedLight], 0.5 * dx, -0.5 * dy, lim);
        v.dirty = true;
        return;
      }
      if (mode === "orbit") orbitCamera(s.camera, -0.4 * dx, 0.4 * dy, lim);
      else panCamera(s.camera, dx, dy, v.canvas.clientHeight, lim);
      v.cameraMoved();
    };
    const up = () => {
      this.dragging = false;
      v.live();
      target.removeEventListener("pointermove", move);
      target.removeEventListener("pointerup", up);
      target.removeEventListener("pointercancel", up);
      v.syncLightUI();
    };
    target.addEventListener("pointermove", move);
    target.addEventListener("pointerup", up);
    target.addEventListener("pointercancel", up);
  }
}
