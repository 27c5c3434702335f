// Meshes from files opened in the page (dropped or picked): OBJ (v, vt, vn, f) and glTF 2.0
// (.glb, or .gltf with its buffers as data: URIs), in the render package's mesh layout
// ({spec, v, i}: float32 position | normal | tangent | uv per vertex, uint32 triangles) with
// btfquilt.render.mesh's conventions (+y up, counter-clockwise fronts, v up the image: glTF's v
// is flipped). As btfquilt.render.mesh.load_mesh: normals the file lacks are generated (smooth,
// area-weighted over coincident positions), UVs it lacks are box-projected (its uv='box'), and
// tangents always come from the UVs (Lengyel's method). Files are untrusted: sizes are bounded
// and every index is checked before use; a failure is an Error saying what is wrong.
import { check } from "./check.js";

export const MAX_FILE_BYTES = 256 * 2 ** 20;
const MAX_VERTICES = 4e6; // after splitting at box-projection seams
const MAX_TRIANGLES = 8e6;
const MAX_NODE_DEPTH = 64;
const MAX_NODE_VISITS = 100000; // a scene's nodes may share children: bound the walk, not the depth
const SUFFIXES = [".obj", ".gltf", ".glb"];
const GLB_MAGIC = 0x46546c67; // "glTF"
const GLB_JSON = 0x4e4f534a;
const GLB_BIN = 0x004e4942;
const IDENTITY = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1];

// The mesh of the file `name` with bytes `buffer` (an ArrayBuffer): {spec, v, i, notes}, notes
// saying what was generated.
export function parseMeshFile(name, buffer) {
  check(buffer.byteLength <= MAX_FILE_BYTES, `${(buffer.byteLength / 2 ** 20).toFixed(0)} MiB; expected at most ${MAX_FILE_BYTES / 2 ** 20} MiB`);
  const lower = name.toLowerCase();
  const dot = lower.lastIndexOf(".");
  const ext = dot >= 0 ? lower.slice(dot) : "";
  check(SUFFIXES.includes(ext), `unknown mesh format ${ext ? `"${ext}"` : "(no suffix)"}; expected ${SUFFIXES.join(", ")}`);
  const raw = ext === ".obj" ? parseObj(new TextDecoder().decode(buffer)) : ext === ".glb" ? parseGlb(buffer) : parseGltf(parseJson(new Uint8Array(buffer)), null);
  return buildMesh(dot > 0 ? name.slice(0, dot) : name, raw);
}

// -- OBJ ------------------------------------------------------------------------------------
function parseObj(text) {
  const pos = [];
  const tex = [];
  const nor = [];
  const corners = new Map(); // "p/t/n" -> vertex
  const verts = []; // [p, t, n] per vertex
  const idx = [];
  const lines = text.split(/\r?\n/);
  for (let ln = 0; ln < lines.length; ++ln) {
    const where = `line ${ln + 1}`;
    const hash = lines[ln].indexOf("#");
    const line = (hash >= 0 ? lines[ln].slice(0, hash) : lines[ln]).trim();
    if (!line) continue;
    const w = line.split(/\s+/);
    const nums = (least) => {
      const v = w.slice(1, 1 + Math.max(least, 3)).map(Number);
      check(w.length > least && v.slice(0, least).every(Number.isFinite), `${where}: expected ${least} numbers after "${w[0]}", got "${line.slice(0, 60)}"`);
      return v;
    };
    const ref = (s, count, what) => {
      check(/^-?\d+$/.test(s), `${where}: "${s}" is not a ${what} index`);
      const i = Number(s);
      const r = i > 0 ? i - 1 : count + i;
      check(i !== 0 && r >= 0 && r < count, `${where}: ${what} index ${s} refers to none of the ${count} defined before it`);
      return r;
    };
    const table = { v: pos, vt: tex, vn: nor }[w[0]];
    if (table) {
      table.push(nums(w[0] === "vt" ? 1 : 3));
      check(table.length <= MAX_VERTICES, `${where}: more than ${MAX_VERTICES} "${w[0]}" lines`);
    } else if (w[0] === "f") {
      check(w.length >= 4, `${where}: a face needs 3 or more vertices`);
      const face = w.slice(1).map((c) => {
        const [p, t, n] = c.split("/");
        const key = [ref(p, pos.length, "vertex"), t ? ref(t, tex.length, "texture coordinate") : -1, n ? ref(n, nor.length, "normal") : -1];
        const k = key.join("/");
        if (!corners.has(k)) {
          corners.set(k, verts.length);
          verts.push(key);
        }
        return corners.get(k);
      });
      for (let k = 1; k + 1 < face.length; ++k) idx.push(face[0], face[k], face[k + 1]);
      check(verts.length <= MAX_VERTICES && idx.length <= 3 * MAX_TRIANGLES, `more than ${MAX_VERTICES} vertices or ${MAX_TRIANGLES} triangles`);
    }
    // Other statements (o, g, s, usemtl, mtllib, l, p) do not change the surface.
  }
  check(idx.length > 0, 'no faces ("f" lines); expected a triangle or polygon mesh');
  const n = verts.length;
  const positions = new Float64Array(3 * n);
  const hasUv = verts.every((v) => v[1] >= 0);
  const hasNormal = verts.every((v) => v[2] >= 0);
  const uvs = hasUv ? new Float64Array(2 * n) : null;
  const normals = hasNormal ? new Float64Array(3 * n) : null;
  verts.forEach(([p, t, q], k) => {
    positions.set(pos[p].slice(0, 3), 3 * k);
    if (uvs) uvs.set([tex[t][0], Number.isFinite(tex[t][1]) ? tex[t][1] : 0], 2 * k);
    if (normals) normals.set(nor[q].slice(0, 3), 3 * k);
  });
  return { positions, normals, uvs, indices: Uint32Array.from(idx) };
}

// -- glTF -----------------------------------------------------------------------------------
function parseJson(bytes) {
  try {
    return JSON.parse(new TextDecoder().decode(bytes));
  } catch (e) {
    throw new Error(`not JSON: ${e.message}`);
  }
}

function parseGlb(buffer) {
  const dv = new DataView(buffer);
  check(buffer.byteLength >= 20 && dv.getUint32(0, true) === GLB_MAGIC, 'not a GLB file: expected the header "glTF"');
  const version = dv.getUint32(4, true);
  check(version === 2, `GLB version ${version}; expected 2`);
  const end = Math.min(dv.getUint32(8, true), buffer.byteLength);
  let json = null;
  let bin = null;
  for (let off = 12; off + 8 <= end; ) {
    const len = dv.getUint32(off, true);
    const type = dv.getUint32(off + 4, true);
    check(off + 8 + len <= end, "a GLB chunk runs past the end of the file");
    const data = new Uint8Array(buffer, off + 8, len);
    if (type === GLB_JSON && !json) json = parseJson(data);
    else if (type === GLB_BIN && !bin) bin = data;
    off += 8 + len + ((4 - (len % 4)) % 4);
  }
  check(json, "no JSON chunk in the GLB file");
  return parseGltf(json, bin);
}

function base64Bytes(text) {
  let s;
  try {
    s = atob(text);
  } catch {
    throw new Error("a data: URI is not valid base64");
  }
  const out = new Uint8Array(s.length);
  for (let k = 0; k < s.length; ++k) out[k] = s.charCodeAt(k);
  return out;
}

function gltfBuffer(b, k, bin) {
  let bytes;
  if (b.uri === undefined) {
    check(k === 0 && bin, `buffer ${k} has no data: expected the GLB's binary chunk or a data: URI`);
    bytes = bin;
  } else {
    const uri = String(b.uri);
    const comma = uri.indexOf(",");
    check(uri.startsWith("data:") && comma > 0 && uri.slice(0, comma).endsWith(";base64"), `buffer ${k} is the separate file "${uri.slice(0, 60)}"; expected embedded data (a .glb, or a .gltf with base64 data: URIs)`);
    bytes = base64Bytes(uri.slice(comma + 1));
  }
  check(Number.isInteger(b.byteLength) && b.byteLength <= bytes.length, `buffer ${k}: ${bytes.length} bytes; expected ${b.byteLength}`);
  return bytes;
}

// componentType -> [bytes, DataView getter, the divisor of a normalized value]
const COMPONENTS = {
  5120: [1, "getInt8", 127],
  5121: [1, "getUint8", 255],
  5122: [2, "getInt16", 32767],
  5123: [2, "getUint16", 65535],
  5125: [4, "getUint32", 0],
  5126: [4, "getFloat32", 0],
};
const WIDTH = { SCALAR: 1, VEC2: 2, VEC3: 3 };

function localMatrix(n) {
  if (n.matrix !== undefined) {
    check(Array.isArray(n.matrix) && n.matrix.length === 16 && n.matrix.every(Number.isFinite), "a node's matrix: expected 16 numbers");
    return n.matrix.map(Number);
  }
  const [tx, ty, tz] = n.translation || [0, 0, 0];
  const [x, y, z, w] = n.rotation || [0, 0, 0, 1];
  const [sx, sy, sz] = n.scale || [1, 1, 1];
  const m = [
    (1 - 2 * (y * y + z * z)) * sx, 2 * (x * y + z * w) * sx, 2 * (x * z - y * w) * sx, 0,
    2 * (x * y - z * w) * sy, (1 - 2 * (x * x + z * z)) * sy, 2 * (y * z + x * w) * sy, 0,
    2 * (x * z + y * w) * sz, 2 * (y * z - x * w) * sz, (1 - 2 * (x * x + y * y)) * sz, 0,
    tx, ty, tz, 1,
  ]; // column-major T R S
  check(m.every(Number.isFinite), "a node's translation, rotation or scale: expected numbers");
  return m;
}

function multiply4(a, b) {
  const m = new Array(16);
  for (let c = 0; c < 4; ++c) for (let r = 0; r < 4; ++r) m[4 * c + r] = a[r] * b[4 * c] + a[4 + r] * b[4 * c + 1] + a[8 + r] * b[4 * c + 2] + a[12 + r] * b[4 * c + 3];
  return m;
}

function parseGltf(json, bin) {
  check(json && typeof json === "object", "expected a glTF JSON object");
  const version = String((json.asset && json.asset.version) || "");
  check(version.startsWith("2."), `glTF version ${version || "(none)"}; expected 2.x`);
  const list = (k) => (Array.isArray(json[k]) ? json[k] : []);
  const buffers = list("buffers").map((b, k) => gltfBuffer(b, k, bin));
  const views = list("bufferViews");
  const accessors = list("accessors");
  const meshes = list("meshes");
  const nodes = list("nodes");

  const read = (k, type, what) => {
    const a = accessors[k];
    check(a && a.type === type, `${what}: accessor ${k}: expected a ${type}`);
    check(a.sparse === undefined && a.bufferView !== undefined, `${what}: accessor ${k}: sparse or without data, which this viewer does not read`);
    const comp = COMPONENTS[a.componentType];
    check(comp, `${what}: accessor ${k}: unknown componentType ${a.componentType}`);
    const [size, getter, divisor] = comp;
    const width = WIDTH[type];
    const view = views[a.bufferView];
    check(view && buffers[view.buffer], `${what}: accessor ${k}: no buffer view ${a.bufferView}`);
    const buf = buffers[view.buffer];
    const viewStart = view.byteOffset || 0;
    const stride = view.byteStride || width * size;
    const start = viewStart + (a.byteOffset || 0);
    const count = a.count;
    check(Number.isInteger(count) && count >= 0 && count <= MAX_VERTICES * 3, `${what}: accessor ${k}: count ${count}`);
    check(count === 0 || (viewStart + view.byteLength <= buf.length && start + (count - 1) * stride + width * size <= viewStart + view.byteLength), `${what}: accessor ${k} runs past its buffer`);
    const dv = new DataView(buf.buffer, buf.byteOffset, buf.length);
    const out = new Float64Array(count * width);
    const scale = a.normalized && divisor ? 1 / divisor : 1;
    for (let e = 0; e < count; ++e) for (let c = 0; c < width; ++c) out[e * width + c] = dv[getter](start + e * stride + c * size, true) * scale;
    return out;
  };

  const instances = [];
  let visits = 0;
  const visit = (k, parent, depth) => {
    check(depth < MAX_NODE_DEPTH && nodes[k], `node ${k}: missing, or nested over ${MAX_NODE_DEPTH} deep`);
    check(++visits <= MAX_NODE_VISITS, `over ${MAX_NODE_VISITS} nodes in the scene's tree`);
    const m = multiply4(parent, localMatrix(nodes[k]));
    if (nodes[k].mesh !== undefined) instances.push([nodes[k].mesh, m]);
    check(instances.length <= 10000, "over 10000 mesh instances");
    for (const c of nodes[k].children || []) visit(c, m, depth + 1);
  };
  const scene = list("scenes")[json.scene || 0];
  if (scene) for (const k of scene.nodes || []) visit(k, IDENTITY, 0);
  else meshes.forEach((_, k) => instances.push([k, IDENTITY]));

  const parts = [];
  for (const [k, m] of instances) {
    const mesh = meshes[k];
    check(mesh && Array.isArray(mesh.primitives), `mesh ${k}: missing, or without primitives`);
    for (const [j, p] of mesh.primitives.entries()) {
      if ((p.mode === undefined ? 4 : p.mode) !== 4) continue; // points and lines have no surface
      const what = `mesh ${k} primitive ${j}`;
      const attr = p.attributes || {};
      check(attr.POSITION !== undefined, `${what}: no POSITION`);
      const pos = read(attr.POSITION, "VEC3", what);
      const n = pos.length / 3;
      const nor = attr.NORMAL !== undefined ? read(attr.NORMAL, "VEC3", what) : null;
      const uv = attr.TEXCOORD_0 !== undefined ? read(attr.TEXCOORD_0, "VEC2", what) : null;
      check(!nor || nor.length === pos.length, `${what}: NORMAL and POSITION differ in count`);
      check(!uv || uv.length === 2 * n, `${what}: TEXCOORD_0 and POSITION differ in count`);
      const idx = p.indices !== undefined ? read(p.indices, "SCALAR", what) : Float64Array.from({ length: n - (n % 3) }, (_, e) => e);
      check(idx.every((e) => Number.isInteger(e) && e >= 0 && e < n), `${what}: an index that is not one of the ${n} vertices`);
      parts.push({ m, pos, nor, uv, idx });
    }
  }
  check(parts.length > 0, "no triangle primitives; expected a triangle mesh");

  const total = parts.reduce((t, p) => t + p.pos.length / 3, 0);
  const triangles = parts.reduce((t, p) => t + Math.floor(p.idx.length / 3), 0);
  check(total <= MAX_VERTICES && triangles <= MAX_TRIANGLES, `more than ${MAX_VERTICES} vertices or ${MAX_TRIANGLES} triangles`);
  const positions = new Float64Array(3 * total);
  const withNormals = parts.every((p) => p.nor);
  const withUvs = parts.every((p) => p.uv);
  const normals = withNormals ? new Float64Array(3 * total) : null;
  const uvs = withUvs ? new Float64Array(2 * total) : null;
  const indices = new Uint32Array(3 * triangles);
  let base = 0;
  let at = 0;
  for (const { m, pos, nor, uv, idx } of parts) {
    const n = pos.length / 3;
    // Normals by the inverse transpose of the linear part (its cofactors).
    const a = [m[0], m[1], m[2]];
    const b = [m[4], m[5], m[6]];
    const c = [m[8], m[9], m[10]];
    const cof = [cross(b, c), cross(c, a), cross(a, b)];
    const flip = dot(a, cof[0]) < 0; // a mirroring transform turns the faces inside out
    const sign = flip ? -1 : 1; // the inverse's 1 / determinant, up to a positive factor
    for (let e = 0; e < n; ++e) {
      const [x, y, z] = [pos[3 * e], pos[3 * e + 1], pos[3 * e + 2]];
      for (let r = 0; r < 3; ++r) positions[3 * (base + e) + r] = m[r] * x + m[4 + r] * y + m[8 + r] * z + m[12 + r];
      if (normals) {
        const q = [nor[3 * e], nor[3 * e + 1], nor[3 * e + 2]];
        for (let r = 0; r < 3; ++r) normals[3 * (base + e) + r] = sign * (cof[0][r] * q[0] + cof[1][r] * q[1] + cof[2][r] * q[2]);
      }
      if (uvs) {
        uvs[2 * (base + e)] = uv[2 * e];
        uvs[2 * (base + e) + 1] = 1 - uv[2 * e + 1]; // glTF's v runs down the image
      }
    }
    for (let t = 0; t + 2 < idx.length; t += 3) {
      indices[at++] = base + idx[t];
      indices[at++] = base + idx[flip ? t + 2 : t + 1];
      indices[at++] = base + idx[flip ? t + 1 : t + 2];
    }
    base += n;
  }
  return { positions, normals, uvs, indices };
}

// -- the mesh -------------------------------------------------------------------------------
const sub = (p, i, j) => [p[3 * i] - p[3 * j], p[3 * i + 1] - p[3 * j + 1], p[3 * i + 2] - p[3 * j + 2]];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];

function unitAt(v, k) {
  const l = Math.hypot(v[3 * k], v[3 * k + 1], v[3 * k + 2]);
  if (l > 0) for (let r = 0; r < 3; ++r) v[3 * k + r] /= l;
  return l;
}

function gather(a, width, src) {
  const out = new Float64Array(width * src.length);
  src.forEach((s, k) => out.set(a.subarray(width * s, width * s + width), width * k));
  return out;
}

// Box-projected UVs (btfquilt.render.mesh's _box_uvs): each face projected along the axis
// nearest its normal, vertices split where their faces project along different axes.
function boxUvs(p, f) {
  const n = p.length / 3;
  const lo = [Infinity, Infinity, Infinity];
  const hi = [-Infinity, -Infinity, -Infinity];
  for (let k = 0; k < n; ++k) for (let r = 0; r < 3; ++r) {
    lo[r] = Math.min(lo[r], p[3 * k + r]);
    hi[r] = Math.max(hi[r], p[3 * k + r]);
  }
  const size = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1e-30);
  const keys = new Map();
  const src = [];
  const uv = [];
  const faces = new Uint32Array(f.length);
  for (let t = 0; t < f.length; t += 3) {
    const fn = cross(sub(p, f[t + 1], f[t]), sub(p, f[t + 2], f[t]));
    const axis = Math.abs(fn[0]) >= Math.abs(fn[1]) && Math.abs(fn[0]) >= Math.abs(fn[2]) ? 0 : Math.abs(fn[1]) >= Math.abs(fn[2]) ? 1 : 2;
    const side = 2 * axis + (fn[axis] >= 0 ? 0 : 1); // 0:+x 1:-x 2:+y 3:-y 4:+z 5:-z
    for (let c = 0; c < 3; ++c) {
      const v = f[t + c];
      const key = 6 * v + side;
      if (!keys.has(key)) {
        const [x, y, z] = [0, 1, 2].map((r) => (p[3 * v + r] - lo[r]) / size);
        keys.set(key, src.length);
        src.push(v);
        uv.push(...[[1 - z, y], [z, y], [x, 1 - z], [x, z], [x, y], [1 - x, y]][side]);
      }
      faces[t + c] = keys.get(key);
    }
  }
  check(src.length <= MAX_VERTICES, `more than ${MAX_VERTICES} vertices after the box projection`);
  return { src, uvs: Float64Array.from(uv), faces };
}

// Smooth normals: area-weighted face normals summed over coincident positions; +y where none.
function generateNormals(p, f) {
  const n = p.length / 3;
  const group = new Uint32Array(n);
  const seen = new Map();
  for (let k = 0; k < n; ++k) {
    const key = `${p[3 * k]},${p[3 * k + 1]},${p[3 * k + 2]}`;
    if (!seen.has(key)) seen.set(key, seen.size);
    group[k] = seen.get(key);
  }
  const acc = new Float64Array(3 * seen.size);
  for (let t = 0; t < f.length; t += 3) {
    const fn = cross(sub(p, f[t + 1], f[t]), sub(p, f[t + 2], f[t]));
    for (let c = 0; c < 3; ++c) for (let r = 0; r < 3; ++r) acc[3 * group[f[t + c]] + r] += fn[r];
  }
  const out = new Float64Array(3 * n);
  for (let k = 0; k < n; ++k) {
    out.set(acc.subarray(3 * group[k], 3 * group[k] + 3), 3 * k);
    if (!(unitAt(out, k) > 0)) out.set([0, 1, 0], 3 * k);
  }
  return out;
}

// Tangents from the UV derivatives of the triangles (btfquilt.render.mesh.generate_tangents).
function generateTangents(p, nrm, uv, f) {
  const n = p.length / 3;
  const s = new Float64Array(3 * n);
  const tt = new Float64Array(3 * n);
  for (let t = 0; t < f.length; t += 3) {
    const [i0, i1, i2] = [f[t], f[t + 1], f[t + 2]];
    const e1 = sub(p, i1, i0);
    const e2 = sub(p, i2, i0);
    const d1 = [uv[2 * i1] - uv[2 * i0], uv[2 * i1 + 1] - uv[2 * i0 + 1]];
    const d2 = [uv[2 * i2] - uv[2 * i0], uv[2 * i2 + 1] - uv[2 * i0 + 1]];
    const det = d1[0] * d2[1] - d2[0] * d1[1];
    const r = Math.abs(det) > 1e-20 ? 1 / det : 0;
    for (let c = 0; c < 3; ++c) {
      const sd = (e1[c] * d2[1] - e2[c] * d1[1]) * r;
      const td = (e2[c] * d1[0] - e1[c] * d2[0]) * r;
      for (const i of [i0, i1, i2]) {
        s[3 * i + c] += sd;
        tt[3 * i + c] += td;
      }
    }
  }
  const out = new Float64Array(4 * n);
  for (let k = 0; k < n; ++k) {
    const nk = [nrm[3 * k], nrm[3 * k + 1], nrm[3 * k + 2]];
    const sk = [s[3 * k], s[3 * k + 1], s[3 * k + 2]];
    const tk = [tt[3 * k], tt[3 * k + 1], tt[3 * k + 2]];
    const d = dot(sk, nk);
    let t = [sk[0] - nk[0] * d, sk[1] - nk[1] * d, sk[2] - nk[2] * d];
    let l = Math.hypot(...t);
    if (l < 1e-12 || !Number.isFinite(l)) {
      t = cross(tk, nk); // from dP/dv where dP/du vanished, else any perpendicular
      l = Math.hypot(...t);
      if (l < 1e-12 || !Number.isFinite(l)) {
        const a = Math.abs(nk[0]) < 0.9 ? [1, 0, 0] : [0, 1, 0];
        const da = dot(a, nk);
        t = [a[0] - nk[0] * da, a[1] - nk[1] * da, a[2] - nk[2] * da];
        l = Math.hypot(...t);
      }
    }
    out.set([t[0] / l, t[1] / l, t[2] / l, dot(cross(nk, t), tk) < 0 ? -1 : 1], 4 * k);
  }
  return out;
}

function buildMesh(label, { positions, normals, uvs, indices }) {
  const notes = [];
  check([positions, normals, uvs].every((a) => !a || a.every(Number.isFinite)), "NaN or infinite values; expected finite numbers");
  // Degenerate triangles (no area) dropped, as the headless loader does.
  const keep = [];
  for (let t = 0; t + 2 < indices.length; t += 3) {
    const c = cross(sub(positions, indices[t + 1], indices[t]), sub(positions, indices[t + 2], indices[t]));
    if (dot(c, c) > 0) keep.push(indices[t], indices[t + 1], indices[t + 2]);
  }
  check(keep.length > 0, "every triangle is degenerate; expected a surface");
  let p = positions;
  let nrm = normals;
  let uv = uvs;
  let f = Uint32Array.from(keep);
  if (!uv) {
    const box = boxUvs(p, f);
    p = gather(p, 3, box.src);
    nrm = nrm && gather(nrm, 3, box.src);
    uv = box.uvs;
    f = box.faces;
    notes.push("no texture coordinates in the file: box-projected ones");
  }
  const n = p.length / 3;
  let zero = !nrm;
  if (nrm) for (let k = 0; k < n; ++k) if (!(unitAt(nrm, k) > 0)) zero = true;
  if (zero) {
    const g = generateNormals(p, f);
    if (!nrm) {
      nrm = g;
      notes.push("no normals in the file: smooth ones generated");
    } else for (let k = 0; k < n; ++k) if (!(Math.hypot(nrm[3 * k], nrm[3 * k + 1], nrm[3 * k + 2]) > 0.5)) nrm.set(g.subarray(3 * k, 3 * k + 3), 3 * k);
  }
  const tan = generateTangents(p, nrm, uv, f);
  const v = new Float32Array(12 * n);
  const lo = [Infinity, Infinity, Infinity];
  const hi = [-Infinity, -Infinity, -Infinity];
  for (let k = 0; k < n; ++k) {
    v.set(p.subarray(3 * k, 3 * k + 3), 12 * k);
    v.set(nrm.subarray(3 * k, 3 * k + 3), 12 * k + 3);
    v.set(tan.subarray(4 * k, 4 * k + 4), 12 * k + 6);
    v.set(uv.subarray(2 * k, 2 * k + 2), 12 * k + 10);
    for (let r = 0; r < 3; ++r) {
      lo[r] = Math.min(lo[r], p[3 * k + r]);
      hi[r] = Math.max(hi[r], p[3 * k + r]);
    }
  }
  const spec = {
    name: label,
    label,
    vertex_count: n,
    index_count: f.length,
    stride: 48,
    attributes: { a_position: { size: 3, offset: 0 }, a_normal: { size: 3, offset: 12 }, a_tangent: { size: 4, offset: 24 }, a_uv: { size: 2, offset: 40 } },
    bounds: [lo, hi],
  };
  return { spec, v, i: f, notes };
}
