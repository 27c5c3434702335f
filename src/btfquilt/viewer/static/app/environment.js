// Environment lighting on the page: the maps (the package's, or a dropped Radiance .hdr file)
// and their table for the material, built here as btfquilt.render.environment builds it
// (EnvironmentTable.build: grid_coefficients, _turn_bands, the texel-PCA contraction with the
// package's G_v, the 8-bit quantization per group and the atlas), so that any map works in a
// static export. Sums in doubles, the tiles rounded to float32 before the quantization, as
// numpy does; a value on a rounding tie may land one level apart.
import { check } from "./check.js";

// A dropped map is read whole: at most this many bytes (the headless reader's bound is larger,
// but the page holds the file, its pixels and their downsampling at once).
export const MAX_HDR_BYTES = 256 * 2 ** 20;
const HDR_MAX_EDGE = 32768; // io/_hdr.py's MAX_EDGE
const MAX_ENV_EDGE = 16384; // environment.MAX_ENV_EDGE
const HEADER_MAX = 1 << 16;
// The background's map of a dropped file: at most this many columns (environment.background_map).
const BACKGROUND_COLS = 1024;
// CIE XYZ (D65) to linear sRGB (io/_images.py's XYZ_TO_LINEAR_SRGB).
const XYZ_TO_RGB = [
  [3.2404542, -1.5371385, -0.4985314],
  [-0.969266, 1.8760108, 0.041556],
  [0.0556434, -0.2040259, 1.0572252],
];

// -- half floats -------------------------------------------------------------------------------
const HALF = new Float32Array(65536);
for (let h = 0; h < 65536; ++h) {
  const e = (h >> 10) & 0x1f;
  const f = h & 0x3ff;
  const v = e === 0 ? f * 2 ** -24 : e === 31 ? (f ? NaN : Infinity) : (1 + f / 1024) * 2 ** (e - 15);
  HALF[h] = h & 0x8000 ? -v : v;
}

// The values of half floats (a Uint16Array) as a Float32Array.
export function halfsToFloats(bits) {
  const out = new Float32Array(bits.length);
  for (let i = 0; i < bits.length; ++i) out[i] = HALF[bits[i]];
  return out;
}

// -- the light basis (render/shaders/basis.glsl's basis_eval; compress.sh and .hsh) -----------
// The basis at the unit direction (dx, dy, dz) into out[0 .. order^2).
function basisEval(dx, dy, dz, order, hsh, out) {
  let x, yy, t, area;
  if (hsh) {
    const z = Math.min(Math.max(dz, 0), 1);
    const tm = 2 * Math.sqrt(z / (1 + z));
    x = tm * dx;
    yy = tm * dy;
    t = 2 * z - 1;
    area = 2 * Math.PI;
  } else {
    x = dx;
    yy = dy;
    t = dz;
    area = 4 * Math.PI;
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
      if (m === 0) out[l * (l + 1)] = k;
      else {
        out[l * (l + 1) + m] = Math.SQRT2 * k * cm;
        out[l * (l + 1) - m] = Math.SQRT2 * k * sm;
      }
      q2 = q1;
      q1 = q;
    }
  }
}

// -- maps ----------------------------------------------------------------------------------------
// A map: {name, rows, cols, radiance (Float32Array rows * cols * 3, row 0 up)}.

// Environment.downsampled: the map area-averaged to cols x rows where its rows are a multiple
// of them, else the nearest texel of each pixel centre; the map itself at that size.
export function downsample(map, cols, rows) {
  const h = map.rows;
  const w = map.cols;
  const r = map.radiance;
  if (h === rows) return r;
  const out = new Float32Array(rows * cols * 3);
  if (h > rows && h % rows === 0) {
    const f = h / rows;
    const acc = new Float64Array(cols * 3);
    for (let y = 0; y < rows; ++y) {
      acc.fill(0);
      let wsum = 0;
      for (let i = 0; i < f; ++i) {
        const yy = y * f + i;
        const wt = Math.sin(((yy + 0.5) * Math.PI) / h);
        wsum += wt;
        const row = yy * w * 3;
        for (let x = 0; x < w; ++x) {
          const o = Math.floor(x / f) * 3;
          acc[o] += wt * r[row + 3 * x];
          acc[o + 1] += wt * r[row + 3 * x + 1];
          acc[o + 2] += wt * r[row + 3 * x + 2];
        }
      }
      for (let k = 0; k < cols * 3; ++k) out[y * cols * 3 + k] = acc[k] / wsum / f;
    }
    return out;
  }
  for (let y = 0; y < rows; ++y) {
    const yy = Math.min(Math.floor(((y + 0.5) * h) / rows), h - 1);
    for (let x = 0; x < cols; ++x) {
      const xx = Math.min(Math.floor(((x + 0.5) * w) / cols), w - 1);
      for (let c = 0; c < 3; ++c) out[(y * cols + x) * 3 + c] = r[(yy * w + xx) * 3 + c];
    }
  }
  return out;
}

// The map as the background shows it (environment.background_map): at most `maxCols` wide.
export function backgroundPixels(map, maxCols = BACKGROUND_COLS) {
  const cols = Math.min(maxCols, map.cols);
  return { cols, rows: cols / 2, radiance: downsample(map, cols, cols / 2) };
}

// -- Radiance HDR (io/_hdr.py) ------------------------------------------------------------------
const RESOLUTION = /^([+-])([XY]) (\d{1,9}) ([+-])([XY]) (\d{1,9})$/;

function latin1(bytes, from, to) {
  let s = "";
  for (let i = from; i < to; ++i) s += String.fromCharCode(bytes[i]);
  return s;
}

// A Radiance .hdr file (its bytes) as {rows, cols, radiance}: RGBE or XYZE, flat or run-length
// encoded, the header's EXPOSURE divided out, row 0 at the top. Errors say what is wrong.
export function decodeHdr(bytes) {
  const fail = (what) => new Error(`not a readable Radiance HDR image: ${what}`);
  if (bytes[0] !== 0x23 || bytes[1] !== 0x3f) throw fail("missing the '#?' signature");
  let end = -1;
  for (let i = 0; i + 1 < Math.min(bytes.length, HEADER_MAX); ++i) {
    if (bytes[i] === 10 && bytes[i + 1] === 10) {
      end = i;
      break;
    }
  }
  if (end < 0) throw fail(`no end of header (an empty line) in the first ${HEADER_MAX} bytes`);
  let xyz = false;
  let exposure = 1;
  for (const line of latin1(bytes, 0, end).split("\n").slice(1)) {
    if (line.startsWith("FORMAT=")) {
      const fmt = line.slice(7).trim();
      if (fmt === "32-bit_rle_xyze") xyz = true;
      else if (fmt !== "32-bit_rle_rgbe") throw fail(`FORMAT='${fmt}'; expected 32-bit_rle_rgbe or _xyze`);
    } else if (line.startsWith("EXPOSURE=")) {
      const e = Number(line.slice(9).trim());
      if (!(Number.isFinite(e) && e > 0)) throw fail(`EXPOSURE=${line.slice(9).trim()} must be a positive number`);
      exposure *= e;
    }
  }
  let nl = -1;
  for (let i = end + 2; i < Math.min(bytes.length, end + 2 + 64); ++i) {
    if (bytes[i] === 10) {
      nl = i;
      break;
    }
  }
  if (nl < 0) throw fail("missing the resolution line");
  const resLine = latin1(bytes, end + 2, nl).trim();
  const m = RESOLUTION.exec(resLine);
  if (!m || m[2] === m[5]) throw fail(`bad resolution line '${resLine.slice(0, 40)}'; expected e.g. '-Y 480 +X 640'`);
  const n1 = Number(m[3]);
  const n2 = Number(m[6]);
  for (const [axis, n] of [[m[2], n1], [m[5], n2]]) {
    if (!(n > 0 && n <= HDR_MAX_EDGE)) throw fail(`${axis} size ${n} outside 1..${HDR_MAX_EDGE}`);
  }
  const [rows, cols] = m[2] === "Y" ? [n1, n2] : [n2, n1];
  if (cols !== 2 * rows || rows < 2 || cols > MAX_ENV_EDGE) {
    throw new Error(`${cols}x${rows} pixels; expected an equirectangular map, width twice the height, at most ${MAX_ENV_EDGE} wide`);
  }
  const raw = new Uint8Array(n1 * n2 * 4);
  let pos = nl + 1;
  const n = bytes.length;
  for (let i = 0; i < n1; ++i) {
    const line = raw.subarray(i * n2 * 4, (i + 1) * n2 * 4);
    if (n2 >= 8 && n2 < 0x8000 && pos + 4 <= n && bytes[pos] === 2 && bytes[pos + 1] === 2 && ((bytes[pos + 2] << 8) | bytes[pos + 3]) === n2) {
      pos += 4;
      for (let ch = 0; ch < 4; ++ch) {
        let x = 0;
        while (x < n2) {
          if (pos >= n) throw fail("truncated run-length data");
          let count = bytes[pos++];
          if (count > 128) {
            count -= 128;
            if (x + count > n2 || pos >= n) throw fail("run-length data overruns the scanline");
            const v = bytes[pos++];
            for (let k = 0; k < count; ++k) line[4 * (x + k) + ch] = v;
          } else {
            if (count === 0 || x + count > n2 || pos + count > n) throw fail("bad or overrunning literal run");
            for (let k = 0; k < count; ++k) line[4 * (x + k) + ch] = bytes[pos++];
          }
          x += count;
        }
      }
    } else {
      let x = 0;
      let shift = 0;
      while (x < n2) {
        if (pos + 4 > n) throw fail("truncated pixel data");
        if (bytes[pos] === 1 && bytes[pos + 1] === 1 && bytes[pos + 2] === 1) {
          if (x === 0) throw fail("a repeat marker starts a scanline");
          const count = bytes[pos + 3] << shift;
          if (x + count > n2) throw fail("repeat marker overruns the scanline");
          for (let k = 0; k < count; ++k) line.copyWithin(4 * (x + k), 4 * (x - 1), 4 * x);
          x += count;
          shift += 8;
          if (shift > 24) throw fail("too many repeat markers in a row");
        } else {
          line.set(bytes.subarray(pos, pos + 4), 4 * x);
          x += 1;
          shift = 0;
        }
        pos += 4;
      }
    }
  }
  // Pixels in the file's scanline order to rows (top first) and columns (left first).
  const scanX = m[2] === "X";
  const ysign = scanX ? m[4] : m[1];
  const xsign = scanX ? m[1] : m[4];
  const radiance = new Float32Array(rows * cols * 3);
  const f32 = Math.fround;
  for (let y = 0; y < rows; ++y) {
    for (let x = 0; x < cols; ++x) {
      const fy = ysign === "+" ? rows - 1 - y : y;
      const fx = xsign === "-" ? cols - 1 - x : x;
      const at = 4 * (scanX ? fx * n2 + fy : fy * n2 + fx);
      const e = raw[at + 3];
      const scale = e === 0 ? 0 : 2 ** (e - 136);
      let v = [0, 1, 2].map((c) => f32(f32((raw[at + c] + 0.5) * scale) / exposure));
      if (xyz) v = XYZ_TO_RGB.map((row) => row[0] * v[0] + row[1] * v[1] + row[2] * v[2]);
      const o = (y * cols + x) * 3;
      for (let c = 0; c < 3; ++c) {
        if (!(Number.isFinite(v[c]) && v[c] >= 0)) throw new Error("expected finite, non-negative radiance");
        radiance[o + c] = v[c];
      }
    }
  }
  return { rows, cols, radiance };
}

// -- the table -----------------------------------------------------------------------------------
// Polar-coordinate directions of an equirectangular map's pixel centres (rows x cols x 3) and
// the solid angles of its rows (environment._pixel_directions).
function pixelDirections(cols, rows) {
  const d = new Float64Array(rows * cols * 3);
  const solid = new Float64Array(rows);
  for (let r = 0; r < rows; ++r) {
    const theta = ((r + 0.5) * Math.PI) / rows;
    const st = Math.sin(theta);
    const ct = Math.cos(theta);
    for (let c = 0; c < cols; ++c) {
      const phi = ((c + 0.5) * 2 * Math.PI) / cols;
      const o = (r * cols + c) * 3;
      d[o] = st * Math.cos(phi);
      d[o + 1] = st * Math.sin(phi);
      d[o + 2] = ct;
    }
    solid[r] = ((Math.cos((r * Math.PI) / rows) - Math.cos(((r + 1) * Math.PI) / rows)) * 2 * Math.PI) / cols;
  }
  return { d, solid };
}

// grid_coefficients: (theta, phi, K + 1, 3) at psi = 0 of the map (cols x rows float32
// radiance), at the package's theta samples (grid_angles): the upper hemisphere of each frame projected on the basis, then its irradiance.
// Turning the normal about the polar axis by whole map columns shifts the map by as many.
function gridCoefficients(radiance, basis, grid, pixels, thetas) {
  const [nt, nphi] = grid;
  const [cols, rows] = pixels;
  const step = cols / nphi;
  check(Number.isInteger(step) && step % 2 === 0, `environment: the map's ${cols} columns are not an even multiple of ${nphi}`);
  const K = basis.count;
  const K1 = K + 1;
  const { d, solid } = pixelDirections(cols, rows);
  const weighted = new Float64Array(rows * cols * 3);
  for (let r = 0; r < rows; ++r) {
    for (let k = 0; k < cols * 3; ++k) weighted[r * cols * 3 + k] = radiance[r * cols * 3 + k] * solid[r];
  }
  const shifts = Array.from({ length: nphi }, (_, f) => Math.trunc((f + 0.5) * step));
  const out = new Float64Array(nt * nphi * K1 * 3);
  const y = new Float64Array(K);
  for (let i = 0; i < nt; ++i) {
    const theta = thetas[i];
    const c = Math.cos(theta);
    const s = Math.sin(theta);
    const base = i * nphi * K1 * 3;
    for (let r = 0; r < rows; ++r) {
      for (let j = 0; j < cols; ++j) {
        const o = (r * cols + j) * 3;
        const lz = s * d[o] + c * d[o + 2]; // (R^T d).z of R = Ry(theta)
        if (!(lz > 0)) continue;
        basisEval(c * d[o] - s * d[o + 2], d[o + 1], lz, basis.order, basis.hsh, y);
        const row = r * cols;
        for (let f = 0; f < nphi; ++f) {
          const w = (row + ((j + shifts[f]) % cols)) * 3;
          const w0 = weighted[w];
          const w1 = weighted[w + 1];
          const w2 = weighted[w + 2];
          let at = base + f * K1 * 3;
          for (let k = 0; k < K; ++k, at += 3) {
            const yk = y[k];
            out[at] += yk * w0;
            out[at + 1] += yk * w1;
            out[at + 2] += yk * w2;
          }
          out[at] += w0;
          out[at + 1] += w1;
          out[at + 2] += w2;
        }
      }
    }
  }
  return out;
}

// _turn_bands: the coefficients (theta, phi, K + 1, 3) for frames turned by each psi sample
// (psi, theta, phi, K, 3): band l's (cos, sin) pair of order m turned by m psi.
function turnBands(a, K, order, npsi, frames) {
  const K1 = K + 1;
  const out = new Float64Array((npsi + 1) * frames * K * 3);
  for (let p = 0; p <= npsi; ++p) {
    const psi = (p * 2 * Math.PI) / npsi;
    for (let fr = 0; fr < frames; ++fr) {
      const src = fr * K1 * 3;
      const dst = (p * frames + fr) * K * 3;
      for (let k = 0; k < K * 3; ++k) out[dst + k] = a[src + k];
      for (let l = 0; l < order; ++l) {
        for (let m = 1; m <= l; ++m) {
          const cm = Math.cos(m * psi);
          const sm = Math.sin(m * psi);
          const ia = (l * (l + 1) + m) * 3;
          const ib = (l * (l + 1) - m) * 3;
          for (let c = 0; c < 3; ++c) {
            const va = a[src + ia + c];
            const vb = a[src + ib + c];
            out[dst + ia + c] = cm * va + sm * vb;
            out[dst + ib + c] = cm * vb - sm * va;
          }
        }
      }
    }
  }
  return out;
}

// EnvironmentTable.build of the map `radiance` (ENV_PIXELS, float32) for the package's
// material: `spec` its material.json `environment`, `defines` its defines (the ENV_ ones
// included), `lightFunctions` the texel-PCA form's G_v (Float32Array (V, 4G, K, 3)) or null.
// {atlas: Uint8Array (depth, height, width, 4), width, height, depth, offset, scale
// (Float32Array (groups + 1) x 4), tiles, ms}.
export function buildTable(radiance, spec, defines, lightFunctions) {
  const t0 = performance.now();
  const grid = spec.grid;
  const [nt, nphi, npsi] = grid;
  const basis = spec.basis;
  const K = basis.count;
  const frames = nt * nphi;
  check(spec.theta.length === nt, `environment: expected ${nt} theta samples`);
  const a = gridCoefficients(radiance, basis, grid, spec.pixels, spec.theta);
  const depth = npsi + 1;
  const cw = nphi + 2; // a column each side: the wrap
  const tileLen = depth * nt * cw * 4;
  const nTiles = defines.ENV_TILES;
  const nGroups = defines.ENV_GROUPS;
  const tiles = new Float32Array(nTiles * tileLen);
  const group = new Int32Array(nTiles);
  // The texel of tile t, slot s at (psi p, frame fr = theta * nphi + phi), phi inside the wrap.
  const at = (t, p, fr, s) => t * tileLen + ((p * nt + Math.floor(fr / nphi)) * cw + (fr % nphi) + 1) * 4 + s;
  if (spec.form === "texel-pca") {
    check(lightFunctions, "environment: the texel-PCA form needs its light functions");
    const groups = spec.layers;
    const V = spec.views;
    const M = 4 * groups;
    check(lightFunctions.length === V * M * K * 3, `environment: expected ${V * M * K * 3} light-function values, got ${lightFunctions.length}`);
    // sum_k G[k] L_k(psi) with L turned by _turn_bands: per order m, the psi = 0 sums
    // P_m = G+ a+ + G- a- and Q_m = G+ a- - G- a+ over the bands, then cos(m psi) P_m + sin(m psi) Q_m.
    const order = basis.order;
    const trig = new Float64Array((npsi + 1) * order * 2);
    for (let p = 0; p <= npsi; ++p) {
      for (let m = 0; m < order; ++m) {
        trig[(p * order + m) * 2] = Math.cos((m * p * 2 * Math.PI) / npsi);
        trig[(p * order + m) * 2 + 1] = Math.sin((m * p * 2 * Math.PI) / npsi);
      }
    }
    const aC = [0, 1, 2].map((c) => {
      const x = new Float64Array(frames * K);
      for (let fr = 0; fr < frames; ++fr) for (let k = 0; k < K; ++k) x[fr * K + k] = a[(fr * (K + 1) + k) * 3 + c];
      return x;
    });
    const g = new Float64Array(K);
    const P = new Float64Array(order);
    const Q = new Float64Array(order);
    for (let v = 0; v < V; ++v) {
      for (let c = 0; c < 3; ++c) {
        const ac = aC[c];
        for (let m = 0; m < M; ++m) {
          for (let k = 0; k < K; ++k) g[k] = lightFunctions[((v * M + m) * K + k) * 3 + c];
          const t = (v * 3 + c) * groups + (m >> 2);
          group[t] = 3 * (m >> 2) + c;
          const base = t * tileLen + 4 + (m & 3);
          for (let fr = 0; fr < frames; ++fr) {
            const x = fr * K;
            P.fill(0);
            Q.fill(0);
            for (let l = 0; l < order; ++l) {
              const i0 = l * (l + 1);
              P[0] += g[i0] * ac[x + i0];
              for (let o = 1; o <= l; ++o) {
                const gp = g[i0 + o];
                const gm = g[i0 - o];
                const ap = ac[x + i0 + o];
                const am = ac[x + i0 - o];
                P[o] += gp * ap + gm * am;
                Q[o] += gp * am - gm * ap;
              }
            }
            const th = Math.floor(fr / nphi);
            const cell = base + (th * cw + (fr - th * nphi)) * 4;
            for (let p = 0; p <= npsi; ++p) {
              let h = P[0];
              for (let o = 1, j = (p * order + 1) * 2; o < order; ++o, j += 2) h += trig[j] * P[o] + trig[j + 1] * Q[o];
              tiles[cell + p * nt * cw * 4] = h;
            }
          }
        }
      }
    }
  } else {
    const coef = turnBands(a, K, basis.order, npsi, frames);
    const layers = spec.layers;
    for (let t = 0; t < layers; ++t) group[t] = t;
    for (let p = 0; p <= npsi; ++p) {
      for (let fr = 0; fr < frames; ++fr) {
        const src = (p * frames + fr) * K * 3;
        for (let i = 0; i < 3 * K; ++i) tiles[at(i >> 2, p, fr, i & 3)] = coef[src + i]; // slot 3 k + c
      }
    }
  }
  const last = nTiles - 1; // the irradiance of the upper hemisphere
  group[last] = nGroups;
  for (let p = 0; p <= npsi; ++p) {
    for (let fr = 0; fr < frames; ++fr) {
      for (let c = 0; c < 3; ++c) tiles[at(last, p, fr, c)] = a[(fr * (K + 1) + K) * 3 + c];
    }
  }
  for (let t = 0; t < nTiles; ++t) {
    for (let row = 0; row < depth * nt; ++row) {
      const o = t * tileLen + row * cw * 4;
      for (let s = 0; s < 4; ++s) {
        tiles[o + s] = tiles[o + nphi * 4 + s];
        tiles[o + (nphi + 1) * 4 + s] = tiles[o + 4 + s];
      }
    }
  }
  // Per group and slot the 8-bit range (environment._zero_code): from the least value to the
  // largest, both widened to 0, in 254 steps moved so that 0 is a code.
  const lo = new Float64Array((nGroups + 1) * 4).fill(Infinity);
  const hi = new Float64Array((nGroups + 1) * 4).fill(-Infinity);
  for (let t = 0; t < nTiles; ++t) {
    const gi = group[t] * 4;
    for (let i = t * tileLen, e = i + tileLen; i < e; i += 4) {
      for (let s = 0; s < 4; ++s) {
        const v = tiles[i + s];
        if (v < lo[gi + s]) lo[gi + s] = v;
        if (v > hi[gi + s]) hi[gi + s] = v;
      }
    }
  }
  const start = new Float64Array(lo.length);
  const span = new Float64Array(lo.length);
  for (let i = 0; i < lo.length; ++i) {
    const a0 = Math.min(lo[i], 0);
    const step = (Math.max(hi[i], 0) - a0) / 254;
    const zero = Math.ceil(-a0 / (step > 0 ? step : 1));
    start[i] = -zero * step;
    span[i] = 255 * step;
  }
  const offset = Float32Array.from(start);
  const scale = Float32Array.from(span);
  const across = defines.ENV_TILES_X;
  const down = Math.ceil(nTiles / across);
  const width = across * cw;
  const height = down * nt;
  const atlas = new Uint8Array(depth * height * width * 4);
  for (let t = 0; t < nTiles; ++t) {
    const gi = group[t] * 4;
    const y0 = Math.floor(t / across) * nt;
    const x0 = (t % across) * cw;
    const f = Float64Array.from([0, 1, 2, 3], (s) => 255 / (span[gi + s] > 0 ? span[gi + s] : 1));
    const o = start.subarray(gi, gi + 4);
    for (let p = 0; p < depth; ++p) {
      for (let th = 0; th < nt; ++th) {
        const src = t * tileLen + (p * nt + th) * cw * 4;
        const dst = ((p * height + y0 + th) * width + x0) * 4;
        for (let i = 0; i < cw * 4; ++i) {
          const x = (tiles[src + i] - o[i & 3]) * f[i & 3];
          let q = Math.round(x);
          if (q - x === 0.5 && q & 1) q -= 1; // np.rint: ties to even
          atlas[dst + i] = q < 0 ? 0 : q > 255 ? 255 : q;
        }
      }
    }
  }
  return { atlas, width, height, depth, offset, scale, tiles: nTiles, ms: performance.now() - t0 };
}

// environment_frame: the matrix (column-major, for uniformMatrix3fv) taking world vectors to
// the polar coordinates of an environment turned by `deg` about +y.
export function environmentFrame(deg) {
  const a = (-deg * Math.PI) / 180;
  const c = Math.cos(a);
  const s = Math.sin(a);
  const ry = [[c, 0, s], [0, 1, 0], [-s, 0, c]];
  const m = [ry[2], ry[0], ry[1]]; // to_polar: (z, x, y) of the turned world
  return [m[0][0], m[1][0], m[2][0], m[0][1], m[1][1], m[2][1], m[0][2], m[1][2], m[2][2]];
}
