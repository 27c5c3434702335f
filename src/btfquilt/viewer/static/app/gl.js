// WebGL2 resources for the render package, uploaded as btfquilt.render.renderer uploads them.

// Per package texture format: internal format, format, type, typed array, channels.
function formats(gl) {
  return {
    rgba8: [gl.RGBA8, gl.RGBA, gl.UNSIGNED_BYTE, Uint8Array, 4],
    rgba16f: [gl.RGBA16F, gl.RGBA, gl.HALF_FLOAT, Uint16Array, 4],
    rgb16f: [gl.RGB16F, gl.RGB, gl.HALF_FLOAT, Uint16Array, 3],
    rg16ui: [gl.RG16UI, gl.RG_INTEGER, gl.UNSIGNED_SHORT, Uint16Array, 2],
    rgba16ui: [gl.RGBA16UI, gl.RGBA_INTEGER, gl.UNSIGNED_SHORT, Uint16Array, 4],
  };
}

export class GLError extends Error {}

const ATTRIBUTES = ["a_position", "a_normal", "a_tangent", "a_uv"]; // btf.vert's inputs

// Compile and link without waiting: the GPU process works on it while the page goes on (the
// status is asked for in finishProgram).
export function startProgram(gl, vertexSource, fragmentSource) {
  const shader = (type, source) => {
    const s = gl.createShader(type);
    gl.shaderSource(s, source);
    gl.compileShader(s);
    return s;
  };
  const vs = shader(gl.VERTEX_SHADER, vertexSource);
  const fs = shader(gl.FRAGMENT_SHADER, fragmentSource);
  const program = gl.createProgram();
  gl.attachShader(program, vs);
  gl.attachShader(program, fs);
  // Fixed attribute locations: one vertex array serves every program of the material.
  ATTRIBUTES.forEach((name, i) => gl.bindAttribLocation(program, i, name));
  gl.linkProgram(program);
  return { program, vs, fs };
}

export function finishProgram(gl, { program, vs, fs }) {
  if (!gl.getProgramParameter(program, gl.LINK_STATUS)) {
    for (const [s, what] of [[vs, "vertex"], [fs, "fragment"]]) {
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) {
        throw new GLError(`the ${what} shader did not compile: ${gl.getShaderInfoLog(s)}`);
      }
    }
    throw new GLError(`the BTF shaders did not link: ${gl.getProgramInfoLog(program)}`);
  }
  return program;
}

// The active uniforms by name (without "[0]"): {location, type, size}.
export function activeUniforms(gl, program) {
  const out = new Map();
  const n = gl.getProgramParameter(program, gl.ACTIVE_UNIFORMS);
  for (let i = 0; i < n; ++i) {
    const info = gl.getActiveUniform(program, i);
    const name = info.name.replace(/\[0\]$/, "");
    out.set(name, { location: gl.getUniformLocation(program, name), type: info.type, size: info.size });
  }
  return out;
}

// Set a uniform the linker kept (unused ones are optimized away, as the renderer's _set).
export function setUniform(gl, uniforms, name, value) {
  const u = uniforms.get(name);
  if (!u) return;
  const v = typeof value === "number" ? [value] : value;
  switch (u.type) {
    case gl.FLOAT: gl.uniform1fv(u.location, new Float32Array(v)); break;
    case gl.FLOAT_VEC2: gl.uniform2fv(u.location, new Float32Array(v)); break;
    case gl.FLOAT_VEC3: gl.uniform3fv(u.location, new Float32Array(v)); break;
    case gl.FLOAT_VEC4: gl.uniform4fv(u.location, new Float32Array(v)); break;
    case gl.FLOAT_MAT3: gl.uniformMatrix3fv(u.location, false, new Float32Array(v)); break;
    case gl.FLOAT_MAT4: gl.uniformMatrix4fv(u.location, false, new Float32Array(v)); break;
    default: gl.uniform1iv(u.location, new Int32Array(v)); break; // int, bool, samplers
  }
}

// Upload levels[0] of a package texture (an ArrayBuffer) as the renderer's _upload does.
export function uploadTexture(gl, spec, buffer) {
  const table = formats(gl);
  if (!(spec.format in table)) throw new GLError(`unknown texture format ${spec.format}`);
  const [internal, format, type, Typed, channels] = table[spec.format];
  const shape = spec.shape;
  const count = shape.reduce((a, b) => a * b, 1);
  if (shape[shape.length - 1] !== channels || buffer.byteLength !== count * Typed.BYTES_PER_ELEMENT) {
    throw new GLError(`${spec.file}: expected ${count * Typed.BYTES_PER_ELEMENT} bytes of ${spec.format}, got ${buffer.byteLength}`);
  }
  const data = new Typed(buffer);
  const target = spec.array ? gl.TEXTURE_2D_ARRAY : gl.TEXTURE_2D;
  const tex = gl.createTexture();
  gl.bindTexture(target, tex);
  gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
  if (spec.array) {
    const [layers, h, w] = shape;
    gl.texImage3D(target, 0, internal, w, h, layers, 0, format, type, data);
  } else {
    const [h, w] = shape;
    gl.texImage2D(target, 0, internal, w, h, 0, format, type, data);
  }
  let bytes = buffer.byteLength;
  if (spec.filter === "trilinear") {
    // GL box-filters the chain from the base level as material._mip_chain does (RGBA16F
    // needs EXT_color_buffer_float enabled, which the caller does first).
    gl.generateMipmap(target);
    gl.texParameteri(target, gl.TEXTURE_MIN_FILTER, gl.LINEAR_MIPMAP_LINEAR);
    gl.texParameteri(target, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
    bytes = Math.round((bytes * 4) / 3);
  } else if (spec.filter === "linear") {
    gl.texParameteri(target, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
    gl.texParameteri(target, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
  } else {
    gl.texParameteri(target, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(target, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
  }
  const wrap = spec.wrap === "repeat" ? gl.REPEAT : gl.CLAMP_TO_EDGE;
  gl.texParameteri(target, gl.TEXTURE_WRAP_S, wrap);
  gl.texParameteri(target, gl.TEXTURE_WRAP_T, wrap);
  return { texture: tex, target, bytes };
}

// A vertex array of a package mesh: the interleaved buffer (Mesh.interleaved()) and uint32
// indices; attributes the program does not use are skipped.
export function createMesh(gl, program, spec, vertices, indices) {
  if (vertices.byteLength !== spec.vertex_count * spec.stride) {
    throw new GLError(`mesh ${spec.name}: expected ${spec.vertex_count * spec.stride} vertex bytes`);
  }
  if (indices.byteLength !== spec.index_count * 4) {
    throw new GLError(`mesh ${spec.name}: expected ${spec.index_count * 4} index bytes`);
  }
  const vao = gl.createVertexArray();
  gl.bindVertexArray(vao);
  const vbo = gl.createBuffer();
  gl.bindBuffer(gl.ARRAY_BUFFER, vbo);
  gl.bufferData(gl.ARRAY_BUFFER, vertices, gl.STATIC_DRAW);
  for (const [name, a] of Object.entries(spec.attributes)) {
    const loc = gl.getAttribLocation(program, name);
    if (loc < 0) continue;
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, a.size, gl.FLOAT, false, spec.stride, a.offset);
  }
  const ibo = gl.createBuffer();
  gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ibo);
  gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, indices, gl.STATIC_DRAW);
  gl.bindVertexArray(null);
  return { vao, count: spec.index_count, bytes: vertices.byteLength + indices.byteLength };
}

// A 3D texture of RGBA8 texels (depth, height, width, 4), linear and clamped, as the renderer
// uploads the environment's table (environment._atlas; a 1x1x1 one when there is none).
export function uploadVolume(gl, data, width, height, depth) {
  const tex = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_3D, tex);
  gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
  gl.texImage3D(gl.TEXTURE_3D, 0, gl.RGBA8, width, height, depth, 0, gl.RGBA, gl.UNSIGNED_BYTE, data);
  gl.texParameteri(gl.TEXTURE_3D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
  gl.texParameteri(gl.TEXTURE_3D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
  for (const p of [gl.TEXTURE_WRAP_S, gl.TEXTURE_WRAP_T, gl.TEXTURE_WRAP_R]) gl.texParameteri(gl.TEXTURE_3D, p, gl.CLAMP_TO_EDGE);
  return { texture: tex, target: gl.TEXTURE_3D, bytes: data.byteLength };
}

// The background's map (rows x cols RGB float32, linear radiance times the intensity) as the
// renderer uploads it: half floats (clipped to the largest it keeps), alpha 1, linear, repeated
// round the columns and clamped at the poles. Into `tex` where given.
export function uploadBackground(gl, radiance, cols, rows, tex = null) {
  const rgba = new Float32Array(rows * cols * 4);
  for (let i = 0; i < rows * cols; ++i) {
    for (let c = 0; c < 3; ++c) rgba[4 * i + c] = Math.min(radiance[3 * i + c], 65000);
    rgba[4 * i + 3] = 1;
  }
  const t = tex || gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, t);
  gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
  gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA16F, cols, rows, 0, gl.RGBA, gl.FLOAT, rgba); // GL rounds to half
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.REPEAT);
  gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
  return t;
}
