// The viewer's state (what setState and getState exchange): its defaults, a copy, checked
// updates, and its form in the page's URL (#view=JSON). Loading a mesh or the dense sample is
// the viewer's; the rest is here.
import * as M from "./math.js";
import { check } from "./check.js";
import { FILTERS, OUTPUTS, OVERLAYS, TONEMAPS } from "./renderer.js";

export const RESOLUTIONS = { auto: 0, 1: 1, 0.5: 0.5, 0.25: 0.25 };
const KEYS = ["mesh", "camera", "lights", "env", "envRotation", "envIntensity", "background", "exposure", "exposureAuto", "fill", "tonemap", "filter", "overlay", "output", "uvScale", "rawSample", "dense", "orbitLight", "continuous", "resolution", "panel", "selectedLight"];
// The keys a shared view carries (output and continuous are for tests and timing).
const URL_KEYS = KEYS.filter((k) => k !== "output" && k !== "continuous");
const URL_PREFIX = "#view=";
// The fill light's default fraction of each light's irradiance (docs/viewer.md): a key-to-fill
// ratio of 4:1, dim beside the lit parts but showing the texture (ACES darkens the shadows).
export const DEFAULT_FILL = 0.25;

function vec3(v, what) {
  check(Array.isArray(v) && v.length === 3 && v.every(Number.isFinite), `${what}: expected 3 finite numbers`);
  return v.map(Number);
}

const MAX_ENV_INTENSITY = 1e12;

// No mesh and no camera yet: setting the first mesh frames it. `env`: the package's first
// environment state (material.json's environment.initial; none without one).
export function defaultState(env = null) {
  const plane = { radius: Math.SQRT2, center: [0, 0, 0] };
  const d = 1.6 * plane.radius;
  return {
    mesh: null,
    camera: null,
    lights: [{ position: M.orbitPosition(45, 55, d), intensity: 2 * d * d, color: [1, 1, 1] }],
    env: env ? env.env : "none",
    envRotation: env ? env.rotation : 0,
    envIntensity: env ? env.intensity : 1,
    background: env ? Boolean(env.background) : false,
    exposure: 1,
    exposureAuto: true,
    fill: DEFAULT_FILL,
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
    selectedLight: 0,
  };
}

export function copyState(s) {
  return {
    mesh: s.mesh,
    camera: { eye: [...s.camera.eye], target: [...s.camera.target], up: [...s.camera.up], fov: s.camera.fov, near: s.camera.near, far: s.camera.far },
    lights: s.lights.map((l) => ({ position: [...l.position], intensity: l.intensity, color: [...l.color] })),
    env: s.env,
    envRotation: s.envRotation,
    envIntensity: s.envIntensity,
    background: s.background,
    exposure: s.exposure,
    exposureAuto: s.exposureAuto,
    fill: s.fill,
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
    selectedLight: s.selectedLight,
  };
}

export function checkKeys(n) {
  for (const k of Object.keys(n)) check(KEYS.includes(k), `setState: unknown key ${k}; expected ${KEYS.join(", ")}`);
}

// Apply update `n` to state `s` key by key (mesh and dense excepted; env only checked to be a
// name: whether the page has it is the viewer's), each value checked first.
export function applyUpdate(s, n, maxLights) {
  const pick = (k, table) => {
    if (n[k] === undefined) return;
    check(n[k] in table, `setState: ${k} ${n[k]}: expected one of ${Object.keys(table).join(", ")}`);
    s[k] = n[k];
  };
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
    check(Array.isArray(n.lights) && n.lights.length >= 1 && n.lights.length <= maxLights, `lights: expected 1 to ${maxLights} point lights`);
    s.lights = n.lights.map((l, i) => {
      const intensity = l.intensity === undefined ? 1 : l.intensity;
      check(Number.isFinite(intensity) && intensity >= 0, `lights[${i}].intensity: expected >= 0`);
      const color = l.color === undefined ? [1, 1, 1] : vec3(l.color, `lights[${i}].color`);
      check(color.every((x) => x >= 0), `lights[${i}].color: expected values >= 0`);
      return { position: vec3(l.position, `lights[${i}].position`), intensity, color };
    });
    s.selectedLight = Math.min(s.selectedLight, s.lights.length - 1);
  }
  if (n.env !== undefined) {
    check(typeof n.env === "string" && n.env.length > 0, "env: expected an environment's name or none");
    s.env = n.env;
  }
  if (n.envRotation !== undefined) {
    check(Number.isFinite(n.envRotation) && Math.abs(n.envRotation) <= 1e6, "envRotation: expected degrees");
    s.envRotation = n.envRotation;
  }
  if (n.envIntensity !== undefined) {
    check(Number.isFinite(n.envIntensity) && n.envIntensity > 0 && n.envIntensity <= MAX_ENV_INTENSITY, `envIntensity: expected > 0 and <= ${MAX_ENV_INTENSITY}`);
    s.envIntensity = n.envIntensity;
  }
  if (n.background !== undefined) s.background = Boolean(n.background);
  if (n.exposure !== undefined) {
    check(Number.isFinite(n.exposure) && n.exposure >= 0, "exposure: expected a number >= 0");
    s.exposure = n.exposure;
    s.exposureAuto = false; // an exposure given is a manual one
  }
  if (n.exposureAuto !== undefined) s.exposureAuto = Boolean(n.exposureAuto);
  if (n.fill !== undefined) {
    check(Number.isFinite(n.fill) && n.fill >= 0 && n.fill <= 1, "fill: expected a number from 0 to 1");
    s.fill = n.fill;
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
    s.selectedLight = n.selectedLight;
  }
}

// Numbers of a shared view: 6 significant digits keep the URL short and the view as it was.
function rounded(x) {
  if (typeof x === "number") return Number(x.toPrecision(6));
  if (Array.isArray(x)) return x.map(rounded);
  if (x && typeof x === "object") return Object.fromEntries(Object.entries(x).map(([k, v]) => [k, rounded(v)]));
  return x;
}

// The URL fragment of state `s`: "#view=" and its shared keys as JSON.
export function stateToHash(s) {
  const c = copyState(s);
  const out = {};
  for (const k of URL_KEYS) out[k] = c[k];
  if (c.exposureAuto) delete out.exposure; // set from the frame again
  return URL_PREFIX + encodeURIComponent(JSON.stringify(rounded(out)));
}

// The update a URL fragment asks for: null for none; an Error's message for one that is not a
// view (checked as setState checks it, on a copy of state `s`, so a bad one changes nothing).
export function stateFromHash(hash, s, maxLights) {
  if (!hash || hash === "#") return null;
  check(hash.startsWith(URL_PREFIX), `expected ${URL_PREFIX}{...}, got ${hash.slice(0, 40)}`);
  let n;
  try {
    n = JSON.parse(decodeURIComponent(hash.slice(URL_PREFIX.length)));
  } catch (e) {
    throw new Error(`not JSON (${e.message})`);
  }
  check(n && typeof n === "object" && !Array.isArray(n), "expected an object of the view's keys");
  for (const k of Object.keys(n)) check(URL_KEYS.includes(k), `unknown key ${k}; expected ${URL_KEYS.join(", ")}`);
  applyUpdate({ ...copyState(s), mesh: s.mesh }, n, maxLights);
  return n;
}
