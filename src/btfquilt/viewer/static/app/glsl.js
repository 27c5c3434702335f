// The shader library on the page: fetch the .glsl files and resolve #include exactly as
// btfquilt.render.glsl does (each file pulled in once per shader, later includes dropped;
// the prelude, then one "#define NAME VALUE" line per define, then the resolved body).

const INCLUDE = String.raw`^\s*#include\s+"([\w.-]+)"\s*$`;

// The names a text includes.
function includes(text) {
  return [...text.matchAll(new RegExp(INCLUDE, "gm"))].map((m) => m[1]);
}

// Fetch `names` from `base` and every file they include: a Map from name to text.
export async function loadLibrary(base, names) {
  const files = new Map();
  let pending = [...new Set(names)];
  while (pending.length) {
    const texts = await Promise.all(
      pending.map(async (name) => {
        const r = await fetch(base + name);
        if (!r.ok) throw new Error(`shader file ${name}: HTTP ${r.status}`);
        return r.text();
      }),
    );
    pending.forEach((name, i) => files.set(name, texts[i]));
    pending = [...new Set(texts.flatMap(includes))].filter((n) => !files.has(n));
  }
  return files;
}

function resolve(name, seen, files) {
  if (seen.has(name)) return "";
  seen.add(name);
  const text = files.get(name);
  if (text === undefined) throw new Error(`no shader file "${name}" (#include)`);
  return text.replace(new RegExp(INCLUDE, "gm"), (_, inc) => resolve(inc, seen, files));
}

// glsl.shader_source(name, defines, prelude).
export function shaderSource(name, defines, prelude, files) {
  const lines = Object.entries(defines)
    .map(([k, v]) => `#define ${k} ${v}\n`)
    .join("");
  return prelude + lines + resolve(name, new Set(), files);
}
