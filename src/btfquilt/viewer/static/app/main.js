// The btfquilt viewer: a material's render package on a mesh, in WebGL2, with the shader files
// of btfquilt.render (see docs/viewer.md). One frame is what btfquilt.render.renderer.Renderer
// draws for the same camera, lights and settings.
//
// Modules: package.js (fetch and check the package), renderer.js (WebGL2), state.js (setState's
// checks), controls.js (camera, lights, panel inputs), ui.js (panel, status, errors), viewer.js
// (the viewer that ties them), and this file: start it and expose the test hook
// window.btfquilt = {ready, setState(s), getState(), renderOnce(), readPixels(),
// timeFrames(n), shaderSources(), gpuInfo(), environmentTable(name), stats, info}.
import { $, showError } from "./ui.js";
import { Viewer } from "./viewer.js";

function toBase64(bytes) {
  let s = "";
  for (let i = 0; i < bytes.length; i += 0x8000) s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
  return btoa(s);
}

const viewer = new Viewer($("view"));
const ready = viewer.init().catch((e) => {
  const message = String((e && e.message) || e);
  showError(message);
  throw new Error(message);
});
ready.catch(() => {}); // reported on the page; a test that awaits it still sees the rejection

window.btfquilt = {
  ready,
  stats: viewer.stats,
  get info() {
    return viewer.mat ? viewer.mat.info : null;
  },
  setState: (s) => viewer.setState(s),
  getState: () => viewer.getState(),
  renderOnce: () => {
    viewer.draw();
  },
  // {width, height, data}: RGBA bytes, top row first, base64.
  readPixels: () => {
    const { width, height, data } = viewer.readPixels();
    return { width, height, data: toBase64(data) };
  },
  // Frame times (ms) at `scale` of the canvas's resolution, each waited for.
  timeFrames: (n, scale = 1) => viewer.timeFrames(n, scale),
  shaderSources: () => ({ ...viewer.sources }),
  gpuInfo: () => viewer.renderer.gpuInfo(),
  // The environment table of map `name` as the page built it: {atlas (base64), width, height,
  // depth, offset, scale (flat, (groups + 1) x 4), tiles, ms}; `fresh`: built again (timed).
  environmentTable: (name, fresh = false) => {
    if (fresh && viewer.envs.has(name)) viewer.envs.get(name).table = null;
    const t = viewer.environmentTable(name);
    return { atlas: toBase64(t.atlas), width: t.width, height: t.height, depth: t.depth, offset: Array.from(t.offset), scale: Array.from(t.scale), tiles: t.tiles, ms: t.ms };
  },
};
