// The start of a single-file page (btfquilt export --single-file; see
// btfquilt.viewer.single_file): inflate the archive that this document carries, answer the
// page's fetch() of a relative URL from it, deriving the textures it leaves out as
// btfquilt.render.material makes them, then load the page's ES modules from blob: URLs with
// their relative imports rewritten. A classic script: a page opened from disk (file://) can
// load no module file. For tests: window.btfquiltSingleFile = {recipes, derive(name)}.
(function () {
  "use strict";

  function showError(message) {
    document.getElementById("error-message").textContent = message;
    document.getElementById("error").hidden = false;
    document.title = "btfquilt viewer: error";
  }

  // -- the archive: uint32 n, n bytes of JSON {files: {name: [offset, length]}, recipes}, data --
  function decodeBase64(text) {
    const bytes = new Uint8Array(Math.floor((text.length * 3) / 4));
    let n = 0;
    for (let i = 0; i < text.length; i += 1 << 20) {
      const part = atob(text.slice(i, i + (1 << 20))); // a multiple of 4 characters
      for (let j = 0; j < part.length; ++j) bytes[n++] = part.charCodeAt(j);
    }
    return bytes.subarray(0, n);
  }

  async function readArchive() {
    const packed = decodeBase64(document.getElementById("btfquilt-archive").textContent.trim());
    if (typeof DecompressionStream === "undefined") throw new Error("this browser has no DecompressionStream: open the page in a current Chromium, Firefox or Safari");
    const stream = new Blob([packed]).stream().pipeThrough(new DecompressionStream("deflate"));
    const buffer = await new Response(stream).arrayBuffer();
    const n = new DataView(buffer).getUint32(0, true);
    const index = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 4, n)));
    const base = 4 + n;
    const files = new Map(Object.entries(index.files).map(([name, [offset, length]]) => [name, new Uint8Array(buffer, base + offset, length)]));
    return { files, recipes: index.recipes };
  }

  // -- half floats and rounding as numpy does them -----------------------------------------
  const f32 = new Float32Array(1);
  const u32 = new Uint32Array(f32.buffer);
  const fround = Math.fround;

  // float32 `x` to the bits of the nearest float16, ties to even (numpy's astype(float16)).
  function toHalf(x) {
    f32[0] = x;
    const b = u32[0];
    const sign = (b >>> 16) & 0x8000;
    const e = (b >>> 23) & 0xff;
    let m = b & 0x7fffff;
    if (e === 0xff) return sign | 0x7c00 | (m ? 0x200 : 0);
    const he = e - 127 + 15;
    if (he >= 0x1f) return sign | 0x7c00;
    if (he <= 0) {
      if (he < -10) return sign;
      m |= 0x800000;
      const shift = 14 - he;
      let hm = m >>> shift;
      const rem = m & ((1 << shift) - 1);
      const halfway = 1 << (shift - 1);
      if (rem > halfway || (rem === halfway && hm & 1)) hm += 1;
      return sign | hm;
    }
    const hm = m >>> 13;
    const rem = m & 0x1fff;
    let h = sign | (he << 10) | hm;
    if (rem > 0x1000 || (rem === 0x1000 && hm & 1)) h += 1; // a carry into the exponent is right
    return h;
  }

  const HALF = new Float32Array(65536);
  for (let h = 0; h < 65536; ++h) {
    const e = (h >> 10) & 0x1f;
    const f = h & 0x3ff;
    const v = e === 0 ? f * 2 ** -24 : e === 31 ? (f ? NaN : Infinity) : (1 + f / 1024) * 2 ** (e - 15);
    HALF[h] = h & 0x8000 ? -v : v;
  }

  // np.rint: to the nearest integer, ties to even.
  function rint(x) {
    const r = Math.round(x);
    return r - x === 0.5 && r % 2 !== 0 ? r - 1 : r;
  }

  // -- the light basis (btfquilt.directions.square_to_hemisphere; compress.sh and .hsh) -----
  function squareToHemisphere(u, v) {
    const a = 2 * u - 1;
    const b = 2 * v - 1;
    const wide = Math.abs(a) > Math.abs(b);
    const r = wide ? a : b;
    const ang = r === 0 ? 0 : wide ? ((Math.PI / 4) * b) / a : Math.PI / 2 - ((Math.PI / 4) * a) / b;
    const x = r * Math.cos(ang);
    const y = r * Math.sin(ang);
    const r2 = Math.min(Math.max(x * x + y * y, 0), 1);
    const s = Math.sqrt(2 - r2);
    return [x * s, y * s, 1 - r2];
  }

  // The basis at direction d into out[at ...], as render/shaders/basis.glsl's basis_eval.
  function basisEval(d, order, hsh, out, at) {
    const norm = Math.hypot(d[0], d[1], d[2]);
    const dx = d[0] / norm;
    const dy = d[1] / norm;
    const dz = d[2] / norm;
    let x, yy, t, area;
    if (hsh) {
      const z = Math.min(Math.max(dz, 0), 1);
      const tm = 2 * Math.sqrt(z / (1 + z));
      [x, yy, t, area] = [tm * dx, tm * dy, 2 * z - 1, 2 * Math.PI];
    } else {
      [x, yy, t, area] = [dx, dy, dz, 4 * Math.PI];
    }
    let cm = 1;
    let sm = 0;
    let qmm = 1;
    let rmm = 1;
    for (let m = 0; m < order; ++m) {
      if (m > 0) {
        const c2 = x * cm - yy * sm;
        sm = x * sm + yy * cm;
        cm = c2;
        qmm *= 2 * m - 1;
        rmm /= (2 * m - 1) * (2 * m);
      }
      let q2 = 0;
      let q1 = 0;
      let ratio = rmm;
      for (let l = m; l < order; ++l) {
        let q;
        if (l === m) q = qmm;
        else if (l === m + 1) q = (2 * m + 1) * t * qmm;
        else q = ((2 * l - 1) * t * q1 - (l + m - 1) * q2) / (l - m);
        if (l > m) ratio *= (l - m) / (l + m);
        const k = Math.sqrt(((2 * l + 1) / area) * ratio) * q;
        if (m === 0) {
          out[at + l * (l + 1)] = k;
        } else {
          out[at + l * (l + 1) + m] = Math.SQRT2 * k * cm;
          out[at + l * (l + 1) - m] = Math.SQRT2 * k * sm;
        }
        q2 = q1;
        q1 = q;
      }
    }
  }

  // -- the recipes ------------------------------------------------------------------------
  function floats(bytes) {
    return new Float32Array(bytes.buffer, bytes.byteOffset, bytes.byteLength / 4);
  }

  // u_light_table of the texel-PCA form: RenderMaterial._pca's table, quantized to bytes.
  function lightTable(rc, files) {
    const vectors = floats(files.get(rc.vectors)); // (M1, J, K, 3)
    const u = rc.view_factor ? floats(files.get(rc.view_factor)) : null; // (V, J); null: identity
    const [M1, J, K, V, res, G] = [rc.components, rc.view_weights, rc.basis.count, rc.views, rc.res, rc.groups];
    const cells = res * res;
    const y = new Float64Array(cells * K);
    for (let r = 0; r < res; ++r) {
      for (let c = 0; c < res; ++c) basisEval(squareToHemisphere((c + 0.5) / res, (r + 0.5) / res), rc.basis.order, rc.basis.hsh, y, (r * res + c) * K);
    }
    for (let i = 0; i < y.length; ++i) y[i] = fround(y[i]);
    const cols = M1 * 3;
    const gv = new Float64Array(K * cols);
    const out = new Uint8Array(3 * V * res * G * res * 4);
    const lo = rc.offset; // index (3 g + c) * 4 + s: channel c of slot 4 g + s
    const step = rc.scale.map((s) => fround(255 / (s > 0 ? s : 1)));
    for (let vi = 0; vi < V; ++vi) {
      for (let kk = 0; kk < K; ++kk) {
        for (let mm = 0; mm < M1; ++mm) {
          for (let ch = 0; ch < 3; ++ch) {
            let s = 0;
            if (u === null) s = vectors[((mm * J + vi) * K + kk) * 3 + ch];
            else for (let j = 0; j < J; ++j) s += u[vi * J + j] * vectors[((mm * J + j) * K + kk) * 3 + ch];
            gv[kk * cols + mm * 3 + ch] = fround(s);
          }
        }
      }
      for (let cell = 0; cell < cells; ++cell) {
        const row = Math.floor(cell / res);
        const col = cell % res;
        for (let mm = 0; mm < M1; ++mm) {
          const g = mm >> 2;
          const slot = mm & 3;
          for (let ch = 0; ch < 3; ++ch) {
            let s = 0;
            for (let kk = 0; kk < K; ++kk) s += y[cell * K + kk] * gv[kk * cols + mm * 3 + ch];
            const k = (3 * g + ch) * 4 + slot;
            const q = rint(fround(fround(fround(s) - lo[k]) * step[k]));
            out[(((3 * vi + ch) * res + row) * (G * res) + g * res + col) * 4 + slot] = Math.min(Math.max(q, 0), 255);
          }
        }
      }
    }
    return out; // padding slots (past M1) stay 0, as their offset and scale are 0
  }

  // The first level of u_mips (render.material._mip_chain): the texels through the map,
  // box-filtered, in half floats.
  function mipLevel(rc, files) {
    const [h, w] = rc.sample;
    const [ho, wo] = rc.map;
    const [layers, hf, wf] = rc.shape;
    const ch = layers * 4;
    const texels = files.get(rc.texels);
    const half = rc.texel_format === "rgba16f";
    const stored = half ? new Uint16Array(texels.buffer, texels.byteOffset, texels.byteLength / 2) : texels;
    const qmap = files.get(rc.qmap);
    const indices = new Uint16Array(qmap.buffer, qmap.byteOffset, qmap.byteLength / 2);
    const inv = fround(1 / 255);
    const data = new Float32Array(h * w * ch); // (texel, channel): RenderMaterial.sample_data
    for (let g = 0; g < layers; ++g) {
      for (let t = 0; t < h * w; ++t) {
        for (let s = 0; s < 4; ++s) {
          const k = g * 4 + s;
          const x = stored[(g * h * w + t) * 4 + s];
          let v;
          if (rc.offset === null) v = HALF[x];
          else if (half) v = fround(rc.offset[k] + fround(rc.scale[k] * HALF[x]));
          else v = fround(rc.offset[k] + fround(rc.scale[k] * fround(x * inv)));
          data[t * ch + k] = v;
        }
      }
    }
    const by = Math.floor(ho / hf);
    const bx = Math.floor(wo / wf);
    const n = by * bx;
    const sum = new Float64Array(ch);
    const out = new Uint16Array(layers * hf * wf * 4);
    for (let r = 0; r < hf; ++r) {
      for (let c = 0; c < wf; ++c) {
        sum.fill(0);
        for (let dy = 0; dy < by; ++dy) {
          for (let dx = 0; dx < bx; ++dx) {
            const q = ((r * by + dy) * wo + c * bx + dx) * 2;
            const at = (indices[q] * w + indices[q + 1]) * ch;
            for (let k = 0; k < ch; ++k) sum[k] += data[at + k];
          }
        }
        for (let k = 0; k < ch; ++k) out[(((k >> 2) * hf + r) * wf + c) * 4 + (k & 3)] = toHalf(fround(sum[k] / n));
      }
    }
    return new Uint8Array(out.buffer);
  }

  const DERIVE = { "light-table": lightTable, mips: mipLevel };

  // -- the modules ------------------------------------------------------------------------
  function moduleLoader(files) {
    const urls = new Map();
    const load = (name, path) => {
      if (urls.has(name)) return urls.get(name);
      if (path.includes(name)) throw new Error(`app/${name}: imports itself (${[...path, name].join(" -> ")})`);
      const bytes = files.get(`app/${name}`);
      if (!bytes) throw new Error(`app/${name}: not in this page`);
      const imports = /(\bfrom\s*|\bimport\s*\(\s*|\bimport\s+)(["'])\.\/([\w.-]+\.js)\2/g;
      const text = new TextDecoder().decode(bytes).replace(imports, (m, pre, q, dep) => (files.has(`app/${dep}`) ? `${pre}${q}${load(dep, [...path, name])}${q}` : m));
      const url = URL.createObjectURL(new Blob([text], { type: "text/javascript" }));
      urls.set(name, url);
      return url;
    };
    return (name) => load(name, []);
  }

  async function start() {
    const { files, recipes } = await readArchive();
    const derived = new Map();
    const derive = (name) => {
      if (!derived.has(name)) {
        const rc = recipes[name];
        derived.set(name, new Promise((resolve) => setTimeout(() => resolve(DERIVE[rc.derive](rc, files)), 0)));
      }
      return derived.get(name);
    };
    const nativeFetch = window.fetch.bind(window);
    window.fetch = async (input, init) => {
      const url = typeof input === "string" ? input : input instanceof URL ? input.href : input.url;
      const name = url.replace(/^\.\//, "");
      if (files.has(name)) return new Response(files.get(name));
      if (Object.hasOwn(recipes, name)) return new Response(await derive(name));
      if (/^[a-z][a-z0-9+.-]*:/i.test(name)) return nativeFetch(input, init);
      return new Response(null, { status: 404, statusText: "Not Found (not in this page)" });
    };
    window.btfquiltSingleFile = { recipes, derive };
    await import(moduleLoader(files)("main.js"));
  }

  start().catch((e) => showError(`this page could not start: ${(e && e.message) || e}`));
})();
