// Vectors, 4x4 matrices and the orbit camera, mirroring btfquilt.render.camera.
//
// Matrices act on column vectors (clip = P * V * world) and are stored column-major in plain
// arrays of 16 numbers (element (row r, column c) at index 4 c + r), which is what
// uniformMatrix4fv(location, false, m) expects. Arithmetic is in doubles; a Float32Array is
// made only for the upload, as the renderer computes in float64 and uploads float32.
// Orbit angles are degrees: the azimuth turns about +y from +z towards +x, the elevation rises
// above the x-z plane.

export const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
export const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
export const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
export const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
export const length = (a) => Math.sqrt(dot(a, a));
export const cross = (a, b) => [
  a[1] * b[2] - a[2] * b[1],
  a[2] * b[0] - a[0] * b[2],
  a[0] * b[1] - a[1] * b[0],
];
export const normalize = (a) => scale(a, 1 / length(a));
const RAD = Math.PI / 180;

export function identity() {
  return [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1];
}

// camera.look_at: eye to the origin, the direction to target to -z, up (made orthogonal) to +y.
export function lookAt(eye, target, up = [0, 1, 0]) {
  const f = normalize(sub(target, eye));
  const s = normalize(cross(f, up));
  const u = cross(s, f);
  // Rows s, u, -f; translation -R eye.
  return [
    s[0], u[0], -f[0], 0,
    s[1], u[1], -f[1], 0,
    s[2], u[2], -f[2], 0,
    -dot(s, eye), -dot(u, eye), dot(f, eye), 1,
  ];
}

// camera.perspective (gluPerspective): near maps to NDC z = -1, far to +1.
export function perspective(fovYDeg, aspect, near, far) {
  const f = 1 / Math.tan((fovYDeg * RAD) / 2);
  const m = new Array(16).fill(0);
  m[0] = f / aspect;
  m[5] = f;
  m[10] = (far + near) / (near - far);
  m[11] = -1;
  m[14] = (2 * far * near) / (near - far);
  return m;
}

// a * b (column-major).
export function multiply(a, b) {
  const m = new Array(16);
  for (let c = 0; c < 4; ++c) {
    for (let r = 0; r < 4; ++r) {
      let v = 0;
      for (let k = 0; k < 4; ++k) v += a[4 * k + r] * b[4 * c + k];
      m[4 * c + r] = v;
    }
  }
  return m;
}

// m * (p, 1): homogeneous clip coordinates [x, y, z, w].
export function transformPoint(m, p) {
  const out = [0, 0, 0, 0];
  for (let r = 0; r < 4; ++r) {
    out[r] = m[r] * p[0] + m[4 + r] * p[1] + m[8 + r] * p[2] + m[12 + r];
  }
  return out;
}

// camera.orbit_position: the point at distance from the origin at these angles.
export function orbitPosition(azimuthDeg, elevationDeg, distance) {
  const az = azimuthDeg * RAD;
  const el = elevationDeg * RAD;
  return [
    distance * Math.cos(el) * Math.sin(az),
    distance * Math.sin(el),
    distance * Math.cos(el) * Math.cos(az),
  ];
}

// The inverse of orbitPosition: {azimuth, elevation, distance} of an offset.
export function toOrbit(offset) {
  const distance = length(offset);
  if (distance === 0) return { azimuth: 0, elevation: 0, distance: 0 };
  const elevation = Math.asin(Math.max(-1, Math.min(1, offset[1] / distance))) / RAD;
  const azimuth = Math.atan2(offset[0], offset[2]) / RAD;
  return { azimuth, elevation, distance };
}

export const clamp = (x, lo, hi) => Math.max(lo, Math.min(hi, x));

// The inverse of a 4x4 matrix (column-major; cofactors, as numpy.linalg.inv up to rounding).
export function invert(m) {
  const [a00, a01, a02, a03, a10, a11, a12, a13, a20, a21, a22, a23, a30, a31, a32, a33] = m;
  const b00 = a00 * a11 - a01 * a10;
  const b01 = a00 * a12 - a02 * a10;
  const b02 = a00 * a13 - a03 * a10;
  const b03 = a01 * a12 - a02 * a11;
  const b04 = a01 * a13 - a03 * a11;
  const b05 = a02 * a13 - a03 * a12;
  const b06 = a20 * a31 - a21 * a30;
  const b07 = a20 * a32 - a22 * a30;
  const b08 = a20 * a33 - a23 * a30;
  const b09 = a21 * a32 - a22 * a31;
  const b10 = a21 * a33 - a23 * a31;
  const b11 = a22 * a33 - a23 * a32;
  const det = b00 * b11 - b01 * b10 + b02 * b09 + b03 * b08 - b04 * b07 + b05 * b06;
  const k = 1 / det;
  return [
    (a11 * b11 - a12 * b10 + a13 * b09) * k,
    (a02 * b10 - a01 * b11 - a03 * b09) * k,
    (a31 * b05 - a32 * b04 + a33 * b03) * k,
    (a22 * b04 - a21 * b05 - a23 * b03) * k,
    (a12 * b08 - a10 * b11 - a13 * b07) * k,
    (a00 * b11 - a02 * b08 + a03 * b07) * k,
    (a32 * b02 - a30 * b05 - a33 * b01) * k,
    (a20 * b05 - a22 * b02 + a23 * b01) * k,
    (a10 * b10 - a11 * b08 + a13 * b06) * k,
    (a01 * b08 - a00 * b10 - a03 * b06) * k,
    (a30 * b04 - a31 * b02 + a33 * b00) * k,
    (a21 * b02 - a20 * b04 - a23 * b00) * k,
    (a11 * b07 - a10 * b09 - a12 * b06) * k,
    (a00 * b09 - a01 * b07 + a02 * b06) * k,
    (a31 * b01 - a30 * b03 - a32 * b00) * k,
    (a20 * b03 - a21 * b01 + a22 * b00) * k,
  ];
}
