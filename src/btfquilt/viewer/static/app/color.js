// The sRGB transfer curve, for the colour picker (sRGB) and the lights (linear).
import { clamp } from "./math.js";

const srgbToLinear = (s) => (s <= 0.04045 ? s / 12.92 : ((s + 0.055) / 1.055) ** 2.4);
const linearToSrgb = (c) => (c <= 0.0031308 ? 12.92 * c : 1.055 * c ** (1 / 2.4) - 0.055);

export function hexToLinear(hex) {
  const n = parseInt(hex.slice(1), 16);
  return [(n >> 16) & 255, (n >> 8) & 255, n & 255].map((v) => srgbToLinear(v / 255));
}

export function linearToHex(c) {
  const v = c.map((x) => Math.round(255 * linearToSrgb(clamp(x, 0, 1))));
  return "#" + v.map((x) => x.toString(16).padStart(2, "0")).join("");
}
