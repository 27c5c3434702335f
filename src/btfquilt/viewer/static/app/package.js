// The render package (docs/viewer.md) and the shader files, fetched over the page's relative
// URLs: material.json checked before use, every failure an Error naming the file.
import { check } from "./check.js";
import { halfsToFloats } from "./environment.js";
import { loadLibrary } from "./glsl.js";

const PACKAGE = "package/";
const SHADERS = "shaders/";
const PACKAGE_FORMAT = "btfquilt-render-package";
const PACKAGE_VERSION = 3;

async function fetchOk(url) {
  const r = await fetch(url);
  if (!r.ok) {
    const status = `${r.status} ${r.statusText}`;
    throw new Error(`${url}: HTTP ${status}${await serverSays(r, status)}`);
  }
  return r;
}

// What the viewer's server gave as the reason (its error page's #error), if more than `status`.
async function serverSays(r, status) {
  try {
    const why = new DOMParser().parseFromString(await r.text(), "text/html").getElementById("error");
    const text = why ? why.textContent.trim() : "";
    return text && text !== status ? `: ${text}` : "";
  } catch {
    return "";
  }
}
const fetchJSON = async (url) => (await fetchOk(url)).json();
const fetchBuffer = async (url) => (await fetchOk(url)).arrayBuffer();

// material.json, refused unless it is a render package of a version this page reads.
export async function loadManifest() {
  const mat = await fetchJSON(PACKAGE + "material.json");
  check(mat.format === PACKAGE_FORMAT, `material.json: expected format ${PACKAGE_FORMAT}`);
  check(mat.version <= PACKAGE_VERSION, `material.json: version ${mat.version} is newer than this viewer reads`);
  return mat;
}

// The dense sample's form (dense.json: defines, uniforms, textures, info, raw), which
// material.json announces (variants.dense); `btfquilt view` builds it on this first request.
export async function fetchDense(mat) {
  const announced = mat.variants.dense;
  check(announced, "dense: this package holds no dense sample");
  const d = await fetchJSON(PACKAGE + announced.file);
  check(d.defines && d.textures && d.uniforms, `${announced.file}: expected defines, uniforms and textures`);
  return d;
}

// The material's shader files and every file they include: a Map from name to text.
export function loadShaders(mat) {
  return loadLibrary(SHADERS, [mat.glsl.vertex, mat.glsl.fragment, ...(mat.glsl.files || [])]);
}

// [name, spec, buffer] of each texture; null for a file `isUploaded` already.
export function fetchTextures(specs, isUploaded) {
  return Promise.all(
    Object.entries(specs).map(async ([n, t]) => [n, t, isUploaded(t.file) ? null : await fetchBuffer(PACKAGE + t.file)]),
  );
}

// A mesh of the package: {spec, v, i} (its JSON, vertex and index buffers).
export async function fetchMesh(mat, name) {
  const entry = mat.meshes.find((m) => m.name === name);
  check(entry, `no mesh ${name}; expected one of ${mat.meshes.map((m) => m.name).join(", ")}`);
  const spec = await fetchJSON(PACKAGE + entry.file);
  const dir = PACKAGE + entry.file.slice(0, entry.file.lastIndexOf("/") + 1);
  const [v, i] = await Promise.all([fetchBuffer(dir + spec.vertices), fetchBuffer(dir + spec.indices)]);
  return { spec, v, i };
}

// The environment of material.json (null: none): its maps, [{name, label, rows, cols,
// radiance (Float32Array, from the half floats)}], and the texel-PCA form's light functions
// (Float32Array, or null).
export async function fetchEnvironment(mat) {
  const env = mat.environment;
  if (!env) return null;
  const maps = await Promise.all(
    env.maps.map(async (m) => {
      const [rows, cols, channels] = m.shape;
      const buffer = await fetchBuffer(PACKAGE + m.file);
      check(channels === 3 && buffer.byteLength === rows * cols * 3 * 2, `${m.file}: expected ${rows}x${cols} RGB half floats`);
      return { name: m.name, label: m.label, rows, cols, radiance: halfsToFloats(new Uint16Array(buffer)) };
    }),
  );
  let functions = null;
  if (env.light_functions) {
    const f = env.light_functions;
    const buffer = await fetchBuffer(PACKAGE + f.file);
    check(buffer.byteLength === f.shape.reduce((a, b) => a * b, 4), `${f.file}: expected float32 of shape ${f.shape.join("x")}`);
    functions = new Float32Array(buffer);
  }
  return { spec: env, maps, functions };
}
