// The page around the canvas: the panel's fields, the light list and handles, the frame
// status line, the keyboard help, the screenshot download and the error box. Input handling
// is controls.js's.
import * as M from "./math.js";
import { linearToHex } from "./color.js";

export const $ = (id) => document.getElementById(id);
const mib = (bytes) => `${(bytes / 2 ** 20).toFixed(2)} MiB`;
const FATAL_TITLE = "btfquilt viewer: cannot show the material";

// The error box over the whole page: the viewer cannot go on.
export function showError(message) {
  const box = $("error");
  box.classList.remove("transient");
  $("error-title").textContent = FATAL_TITLE;
  $("error-close").hidden = true;
  $("error-message").textContent = message;
  box.hidden = false;
  document.title = "btfquilt viewer: error";
}

// The error box as a banner that the viewer goes on under (a file or a URL it could not use):
// dismissed with its button or Esc. A fatal error stays.
export function showProblem(title, message) {
  const box = $("error");
  if (!box.hidden && !box.classList.contains("transient")) return;
  box.classList.add("transient");
  $("error-title").textContent = title;
  $("error-close").hidden = false;
  $("error-message").textContent = message;
  box.hidden = false;
}

export function hideProblem() {
  const box = $("error");
  if (box.classList.contains("transient")) box.hidden = true;
}

// The keyboard help's rows: [keys, what they do].
export function fillHelp(rows) {
  $("help-keys").replaceChildren(
    ...rows.map(([keys, does]) => {
      const tr = document.createElement("tr");
      const th = document.createElement("th");
      const kbd = document.createElement("kbd");
      kbd.textContent = keys;
      th.appendChild(kbd);
      const td = document.createElement("td");
      td.textContent = does;
      tr.append(th, td);
      return tr;
    }),
  );
}

// Show (true), hide (false) or flip (undefined) the keyboard help; whether it is shown.
export function toggleHelp(show) {
  const help = $("help");
  help.hidden = show === undefined ? !help.hidden : !show;
  return !help.hidden;
}

// A line under the frame time: what the viewer did or why the frame looks as it does.
export function showNotice(text) {
  const el = $("status-notice");
  if (el.textContent !== (text || "")) el.textContent = text || "";
}

// CSS pixels of the canvas's right side that the panel covers (0 when it is hidden).
export function panelInset(canvas) {
  const panel = $("panel");
  if (panel.classList.contains("hidden")) return 0;
  const r = panel.getBoundingClientRect();
  return r.width > 0 ? M.clamp(canvas.clientWidth - r.left, 0, canvas.clientWidth - 1) : 0;
}

// One more entry in the environment list (the package's maps, then files opened in the page).
export function addEnvOption(name, label) {
  const o = document.createElement("option");
  o.value = name;
  o.textContent = label;
  $("env").appendChild(o);
}

// The environment's fields from state `s` (`available`: the package has environment lighting),
// and the note that the dense sample is not lit by it.
export function syncEnvironment(s, available) {
  $("env").value = s.env;
  $("env").disabled = !available;
  $("env-open").disabled = !available;
  const off = s.env === "none";
  for (const id of ["env-rotation", "env-intensity", "env-background"]) $(id).disabled = off;
  $("env-rotation").value = ((((s.envRotation + 180) % 360) + 360) % 360) - 180;
  $("env-rotation-value").textContent = `${Number(s.envRotation.toFixed(1))}°`;
  $("env-intensity").value = Math.log2(s.envIntensity);
  $("env-intensity-value").textContent = s.envIntensity < 100 ? s.envIntensity.toFixed(2) : s.envIntensity.toPrecision(3);
  $("env-background").checked = s.background;
  const note = $("env-note");
  note.hidden = !(s.dense && !off);
  note.textContent = "The dense sample is lit by the point lights and the fill only: the environment lights the compressed form, through its light coefficients.";
}

// One more entry in the mesh list: a mesh file opened in the page.
export function addMeshOption(name, label) {
  const o = document.createElement("option");
  o.value = name;
  o.textContent = `${label} (file)`;
  $("mesh").appendChild(o);
}

// What does not change: the mesh list, the material's information, which toggles apply.
export function fillPanel(mat, gpuBytes) {
  const info = mat.info;
  const select = $("mesh");
  for (const m of mat.meshes) {
    const o = document.createElement("option");
    o.value = m.name;
    o.textContent = m.name === "custom" ? `${m.label} (file)` : m.label;
    select.appendChild(o);
  }
  $("title").textContent = `${info.name}`;
  document.title = `${info.name} — btfquilt viewer`;
  $("info-name").textContent = `${info.name} (${info.bundle || ""}, ${info.form}, ${info.sample[0]}×${info.sample[1]} texels)`;
  $("info-directions").textContent = `${info.views} views × ${info.lights} lights`;
  $("info-ratio").textContent = info.ratio ? `${info.ratio}:1 (payload ${mib(info.payload_bytes)}, bundle ${mib(info.bundle_bytes)})` : "–";
  $("info-ratio").title = info.ratio_definition ? `compression ratio: ${info.ratio_definition}` : "";
  $("info-psnr").textContent = info.psnr != null ? `${info.psnr.toFixed(2)} dB` + (info.psnr_heldout != null ? ` (held-out lights ${info.psnr_heldout.toFixed(2)} dB)` : "") : "– (not in the manifest)";
  const q = info.quilting_map || { size: info.output, source: "" };
  $("info-qmap").textContent = `${q.size[0]}×${q.size[1]} texels (${q.source}${q.patch ? `, patch ${q.patch}` : ""})`;
  showGpuMemory(gpuBytes);
  if (!mat.variants.raw) $("raw-sample").disabled = true;
  const dense = mat.variants.dense;
  $("dense-sample").disabled = !dense;
  $("dense-label").title = dense
    ? `the sample ${info.dense.path} itself, interpolated among the measured directions (${mib(dense.info.gpu_bytes_total)} uploaded on first use; no mips)`
    : (info.dense && info.dense.unavailable) || "no dense sample in this package";
}

export function showGpuMemory(bytes) {
  $("info-gpu").textContent = mib(bytes);
}

export function showDenseLoading(bytes) {
  $("info-shown").textContent = `loading the dense sample (${mib(bytes)})…`;
}

// The panel's inputs from state `s` (the light list and its fields: syncLights).
export function syncPanel(s, info) {
  $("mesh").value = s.mesh;
  $("filter").value = s.filter;
  $("tonemap").value = s.tonemap;
  syncExposure(s);
  $("fill").value = s.fill;
  $("fill-value").textContent = s.fill.toFixed(2);
  $("uv-scale").value = s.uvScale[0];
  $("uv-scale-value").textContent = s.uvScale[0] === s.uvScale[1] ? `${s.uvScale[0]}` : `${s.uvScale[0]}, ${s.uvScale[1]}`;
  $("overlay-qmap").checked = s.overlay === "quilting-map";
  $("overlay-seams").checked = s.overlay === "seams";
  $("raw-sample").checked = s.rawSample;
  $("dense-sample").checked = s.dense;
  const c = info.components ? `, ${info.components[0]} of ${info.components[1]} components` : "";
  $("info-shown").textContent = s.dense ? "dense sample (uncompressed)" : `compressed (${info.form}${c})`;
  $("orbit-light").checked = s.orbitLight;
  $("continuous").checked = s.continuous;
  $("resolution").value = String(s.resolution);
  $("panel").classList.toggle("hidden", !s.panel);
}

// The exposure's fields (the automatic exposure changes it as the view changes).
export function syncExposure(s) {
  $("exposure").value = Math.log2(Math.max(s.exposure, 1e-6));
  $("exposure-value").textContent = s.exposure < 100 ? s.exposure.toFixed(2) : s.exposure.toPrecision(3);
  $("exposure-auto").checked = s.exposureAuto;
}

// The light list (a button per light, `onSelect(i)` on click) and the selected light's fields.
export function syncLights(s, maxLights, onSelect) {
  const list = $("light-list");
  list.replaceChildren(
    ...s.lights.map((l, i) => {
      const b = document.createElement("button");
      b.type = "button";
      b.textContent = `light ${i + 1}`;
      b.className = i === s.selectedLight ? "selected" : "";
      b.addEventListener("click", () => onSelect(i));
      return b;
    }),
  );
  const l = s.lights[s.selectedLight];
  $("light-intensity").value = Math.log2(Math.max(l.intensity, 1e-6));
  $("light-intensity-value").textContent = l.intensity.toFixed(2);
  $("light-color").value = linearToHex(l.color);
  $("light-add").disabled = s.lights.length >= maxLights;
  $("light-remove").disabled = s.lights.length <= 1;
}

// A handle over each light where the view projection `vp` puts it; `onGrab(event, i)` on
// pointerdown.
export function placeHandles(s, vp, canvas, onGrab) {
  const box = $("handles");
  const lights = s.lights;
  while (box.children.length > lights.length) box.lastChild.remove();
  while (box.children.length < lights.length) {
    const h = document.createElement("div");
    h.className = "handle";
    const i = box.children.length;
    h.title = `light ${i + 1}: drag to move it around the object`;
    h.addEventListener("pointerdown", (e) => onGrab(e, i));
    box.appendChild(h);
  }
  const w = canvas.clientWidth;
  const h = canvas.clientHeight;
  lights.forEach((l, i) => {
    const el = box.children[i];
    const p = M.transformPoint(vp, l.position);
    el.hidden = p[3] <= 0;
    el.style.left = `${((p[0] / p[3]) * 0.5 + 0.5) * w}px`;
    el.style.top = `${(0.5 - (p[1] / p[3]) * 0.5) * h}px`;
    el.style.background = linearToHex(l.color);
    el.classList.toggle("selected", i === s.selectedLight);
  });
}

// Frames per second over the last second and the frame's size, shown twice a second.
export class FrameStatus {
  constructor() {
    this.frames = [];
    this.shownAt = 0;
  }

  count(t) {
    this.frames.push(t);
  }

  // live: frames are drawn continuously; frameMs: the last frame's cost (or undefined).
  show(t, { live, frameMs, width, height, drawnScale }) {
    const frames = this.frames;
    while (frames.length && frames[0] < t - 1000) frames.shift();
    if (t - this.shownAt < 500) return;
    this.shownAt = t;
    const n = frames.length;
    const frame = frameMs === undefined ? "" : `, last frame ${frameMs.toFixed(1)} ms`;
    $("info-fps").textContent =
      live && n > 1 ? `${(((n - 1) * 1000) / (frames[n - 1] - frames[0])).toFixed(1)}${frame}` : `idle (renders on change${frame})`;
    $("info-size").textContent = `${width}×${height}` + (drawnScale < 1 ? ` (${Math.round(100 * drawnScale)}% while moving)` : "");
    $("status-frame").textContent = frameMs === undefined ? "" : `frame ${frameMs.toFixed(1)} ms` + (drawnScale < 1 ? ` at ${Math.round(100 * drawnScale)}%` : "");
  }
}

// Download the canvas as a PNG (call it in the task that drew the frame).
export function downloadCanvas(canvas, filename) {
  canvas.toBlob((blob) => {
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = filename;
    document.body.appendChild(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 10000);
  }, "image/png");
}
