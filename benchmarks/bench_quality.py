"""Benchmark of synthesis quality on photographs we did not make (issue 22).

Three metrics, written here independently of the quilting code:

- (a) local fidelity: the RMS distance (0-255, over a patch's pixels and channels) of every 7x7
  output patch (stride 2) to its nearest 7x7 input patch, by exact search (brute force on
  integer patch vectors, exact in float32 BLAS); seams, blur and invented structure all raise
  it. Mean and 99th percentile.
- (b) verbatim copying: over the 16x16 output windows (stride 8), each with the offset (input
  position minus output position) of its nearest input window, the fraction whose offset
  equals that of the window to its right and that of the window below.
- (c) tone: the earth mover's distance between the grey (Rec. 601 luma) histograms of output
  and input (``scipy.stats.wasserstein_distance``).

Inputs: scikit-image's brick, gravel and grass cropped [100:228, 100:228] (``pip install
scikit-image``); Debian gimp-data's patterns brick, burlap, stone33 (centre 128), bark and walnut
(``apt-get install gimp-data``, read from their .pat files). Outputs of 256 and 512 (``--quick``:
256, seed 0), seeds 0-2, 32-pixel patches. Methods: btfquilt's defaults; a plain Efros-Freeman
written below (overlap 5, a random candidate within 1.1x the best overlap error, the
minimum-error boundary cut) as the reference figure; Embark's ``texture-synthesis`` and
``gimp-texturize``, installed now where missing (:data:`EMBARK_INSTALL`, :data:`TEXTURIZE_INSTALL`
as root; at most ``--install-minutes`` each), else skipped with the reason. Prints a table, then
one JSON line, and writes a labelled contact sheet (input, btfquilt, E-F per input, seed 0, 256).

BTFs: the built-in materials and the path-traced ones of benchmarks/_path_traced.py (``--stores``,
rendered when missing; ``--no-path-traced`` leaves them out), 64 -> 256 with synthesize's
defaults: the seam ratio at seeds 0-7 (``--btf-seeds``; target at most 1.5) beside random
tiling's, and on seed 0 the three metrics on three view/light images of the sample and of the
synthesized texture (the sample rendered from its compressed model, 8-bit sRGB with its 99th
percentile at 0.9), beside random tiling; their rows join the contact sheet. ``--no-btf``:
photographs only.

    python benchmarks/bench_quality.py [--quick] [--sheet quality_sheet.png] [--seeds 0 1 2]
        [--no-btf] [--btf-seeds 0 1 ...] [--stores DIR] [--no-path-traced]
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import shutil
import struct
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from _path_traced import MATERIALS as PATH_TRACED
from _path_traced import PREFIX, path_traced_store
from bench_synth import material
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray
from PIL import Image, ImageDraw
from scipy.signal import correlate
from scipy.stats import wasserstein_distance

from btfquilt.btf import open_btf
from btfquilt.color import to_uint8
from btfquilt.compress import compress, preset
from btfquilt.sample import MATERIALS
from btfquilt.synth.btf_synthesis import btf_seam_ratio, render_pair, synthesize
from btfquilt.synth.image import quilt_image
from btfquilt.synth.quilt import random_tiling

PATCH = 32
PATTERNS = Path("/usr/share/gimp/2.0/patterns")
GIMP_PATTERNS = {  # name: (file, centre crop or None)
    "gimp brick": ("Stone/brick.pat", None),
    "gimp burlap": ("Fabric/burlap.pat", None),
    "gimp stone33": ("Stone/stone33.pat", 128),
    "gimp bark": ("Wood/bark.pat", None),
    "gimp walnut": ("Wood/walnut.pat", 128),
}

Image8 = NDArray[np.uint8]


# -- inputs --------------------------------------------------------------------------------


def read_pat(path: Path) -> Image8:
    """A GIMP pattern: a big-endian header (size, version, width, height, bytes per pixel,
    "GPAT", a name), then the pixels, row by row."""
    data = path.read_bytes()
    header, version, w, h, depth = struct.unpack(">5I", data[:20])
    if data[20:24] != b"GPAT" or version != 1 or len(data) - header != w * h * depth:
        raise ValueError(f"{path}: not a version-1 GIMP pattern")
    px = np.frombuffer(data, np.uint8, w * h * depth, header).reshape(h, w, depth)
    if depth in (1, 2):
        px = np.repeat(px[..., :1], 3, axis=-1)
    return np.ascontiguousarray(px[..., :3])


def centre(img: Image8, n: int | None) -> Image8:
    if n is None:
        return img
    y, x = (img.shape[0] - n) // 2, (img.shape[1] - n) // 2
    return img[y : y + n, x : x + n]


def load_inputs() -> tuple[dict[str, Image8], list[str]]:
    inputs: dict[str, Image8] = {}
    skipped = []
    try:
        from skimage import data
    except ImportError:
        skipped.append("scikit-image inputs: skipped: scikit-image not installed")
    else:
        for name in ("brick", "gravel", "grass"):
            grey = getattr(data, name)()[100:228, 100:228]
            inputs[f"skimage {name}"] = np.repeat(grey[..., None], 3, axis=-1)
    if not PATTERNS.is_dir():
        skipped.append(f"gimp-data inputs: skipped: {PATTERNS} missing (apt-get install gimp-data)")
    else:
        for name, (file, crop) in GIMP_PATTERNS.items():
            inputs[name] = centre(read_pat(PATTERNS / file), crop)
    return inputs, skipped


# -- metrics -------------------------------------------------------------------------------


def _grey_or_colour(img: Image8) -> NDArray[np.float32]:
    # Shifted to -128..127: integer vectors whose dot products (up to 1024 terms) stay below
    # 2^24, so float32 BLAS computes them exactly, in any order.
    f = img.astype(np.float32) - 128
    return f[..., :1] if np.all(img == img[..., :1]) else f


def _patches(f: NDArray[np.float32], n: int, stride: int) -> NDArray[np.float32]:
    w = sliding_window_view(f, (n, n), axis=(0, 1))[::stride, ::stride]  # (y, x, c, n, n)
    return w.reshape(w.shape[0], w.shape[1], -1)


def nearest(
    inp: NDArray[np.float32], out: NDArray[np.float32], n: int, stride: int
) -> tuple[NDArray[np.float64], NDArray[np.intp], tuple[int, int]]:
    """Exact nearest input n x n patch (stride 1) of every output patch (``stride``), by brute
    force: distances, input indices (the first of equals) and the output grid's shape."""
    a = np.ascontiguousarray(_patches(inp, n, 1).reshape(-1, n * n * inp.shape[-1]))
    q = _patches(out, n, stride)
    grid = q.shape[:2]
    q = np.ascontiguousarray(q.reshape(-1, a.shape[1]))
    a2 = np.sum(a.astype(np.float64) ** 2, axis=1)
    dist = np.empty(len(q))
    index = np.empty(len(q), np.intp)
    for i in range(0, len(q), 1024):
        block = q[i : i + 1024]
        d2 = a2[None, :] - 2 * (block @ a.T).astype(np.float64)  # exact integers
        j = np.argmin(d2, axis=1)
        q2 = np.sum(block.astype(np.float64) ** 2, axis=1)
        dist[i : i + 1024] = np.sqrt(np.maximum(d2[np.arange(len(j)), j] + q2, 0))
        index[i : i + 1024] = j
    return dist, index, grid


def local_fidelity(inp: Image8, out: Image8) -> tuple[float, float]:
    fi, fo = _grey_or_colour(inp), _grey_or_colour(out)
    dist, _, _ = nearest(fi, fo, 7, 2)
    rms = dist / np.sqrt(49 * fi.shape[-1])
    return float(rms.mean()), float(np.percentile(rms, 99))


def verbatim_copying(inp: Image8, out: Image8) -> float:
    """The fraction of windows (with a right and a lower neighbour) whose nearest-input offset
    equals both neighbours'."""
    fi, fo = _grey_or_colour(inp), _grey_or_colour(out)
    _, index, (gy, gx) = nearest(fi, fo, 16, 8)
    iy, ix = np.divmod(index.reshape(gy, gx), fi.shape[1] - 15)
    oy, ox = np.mgrid[:gy, :gx] * 8
    off = np.stack([iy - oy, ix - ox], axis=-1)
    right = np.all(off[:-1, 1:] == off[:-1, :-1], axis=-1)
    below = np.all(off[1:, :-1] == off[:-1, :-1], axis=-1)
    return float(np.mean(right & below))


def luma(img: Image8) -> NDArray[np.float64]:
    return (img[..., :3].astype(np.float64) @ [0.299, 0.587, 0.114]).ravel()


def tone(inp: Image8, out: Image8) -> float:
    return float(wasserstein_distance(luma(inp), luma(out)))


def metrics(inp: Image8, out: Image8) -> dict[str, float]:
    a_mean, a_p99 = local_fidelity(inp, out)
    return {"a_mean": a_mean, "a_p99": a_p99, "b": verbatim_copying(inp, out), "c": tone(inp, out)}


# -- a plain Efros-Freeman -----------------------------------------------------------------


def _min_cut(err: NDArray[np.float64]) -> NDArray[np.bool_]:
    """The minimum-error vertical path through ``err`` (rows, overlap columns): True right of it
    (the new patch's side), the path's own pixel included."""
    h, w = err.shape
    cost = err.copy()
    for y in range(1, h):
        prev = np.pad(cost[y - 1], 1, constant_values=np.inf)
        cost[y] += np.minimum(np.minimum(prev[:-2], prev[1:-1]), prev[2:])
    keep = np.zeros((h, w), bool)
    x = int(np.argmin(cost[-1]))
    for y in range(h - 1, -1, -1):
        if y < h - 1:
            lo, hi = max(x - 1, 0), min(x + 2, w)
            x = lo + int(np.argmin(cost[y, lo:hi]))
        keep[y, x:] = True
    return keep


def efros_freeman(
    img: Image8, size: int, patch: int = PATCH, overlap: int = 5, seed: int = 0
) -> Image8:
    """Image quilting as Efros and Freeman (2001) describe it: patches in raster order, each a
    random one of the sample's patches whose SSD over the overlap is within 1.1x the best,
    joined along the minimum-error boundary cut."""
    rng = np.random.default_rng(seed)
    src = img.astype(np.float64)
    h, w, c = src.shape
    step = patch - overlap
    n = -(-(size - overlap) // step)
    canvas_n = n * step + overlap
    out = np.zeros((canvas_n, canvas_n, c))
    sq = np.sum(src**2, axis=-1)

    def window_sums(field: NDArray[np.float64], mask: NDArray[np.float64]) -> NDArray[np.float64]:
        """The sum over the mask of ``field`` at every position of a patch in the sample."""
        return correlate(field, mask, mode="valid", method="fft")

    for by in range(n):
        for bx in range(n):
            y, x = by * step, bx * step
            if by == 0 and bx == 0:
                sy, sx = rng.integers(0, h - patch + 1), rng.integers(0, w - patch + 1)
                out[:patch, :patch] = src[sy : sy + patch, sx : sx + patch]
                continue
            mask = np.zeros((patch, patch))
            if bx > 0:
                mask[:, :overlap] = 1
            if by > 0:
                mask[:overlap, :] = 1
            tmpl = out[y : y + patch, x : x + patch]
            # SSD = sum m I^2 - 2 sum m I T + sum m T^2, at every sample position.
            ssd = window_sums(sq, mask) + np.sum(mask[..., None] * tmpl**2)
            for ch in range(c):
                ssd -= 2 * window_sums(src[..., ch], mask * tmpl[..., ch])
            ssd = np.maximum(ssd, 0)
            ok = np.flatnonzero(ssd.ravel() <= 1.1 * ssd.min() + 1e-9)
            sy, sx = np.divmod(int(rng.choice(ok)), w - patch + 1)
            new = src[sy : sy + patch, sx : sx + patch]
            err = np.sum((new - tmpl) ** 2, axis=-1)
            keep = np.ones((patch, patch), bool)
            if bx > 0:
                keep[:, :overlap] &= _min_cut(err[:, :overlap])
            if by > 0:
                keep[:overlap, :] &= _min_cut(err[:overlap, :].T).T
            out[y : y + patch, x : x + patch] = np.where(keep[..., None], new, tmpl)
    return np.clip(np.round(out[:size, :size]), 0, 255).astype(np.uint8)


# -- the peers -----------------------------------------------------------------------------


def btfquilt(img: Image8, size: int, seed: int) -> Image8:
    out, _ = quilt_image(img, (size, size), PATCH, seed=seed, threads=1, progress=False)
    return out


def _embark_exe() -> Path:
    return Path(shutil.which("texture-synthesis") or Path.home() / ".cargo/bin/texture-synthesis")


def _texturize_found() -> bool:
    plugin = list(Path("/usr/lib/gimp").glob("*/plug-ins/texturize*"))
    return bool(shutil.which("gimp-console-2.10") and plugin)


def embark(img: Image8, size: int, seed: int, *, tmp: Path) -> Image8:
    exe = str(_embark_exe())
    Image.fromarray(img).save(tmp / "in.png")
    cmd = [exe, "--out-size", f"{size}x{size}", "--seed", str(seed), "--out", str(tmp / "e.png")]
    subprocess.run([*cmd, "generate", str(tmp / "in.png")], check=True, capture_output=True)
    with Image.open(tmp / "e.png") as im:
        return np.asarray(im.convert("RGB"))


def texturize(img: Image8, size: int, seed: int, *, tmp: Path) -> Image8:
    """Graphcut textures (Kwatra 2003) as Debian's gimp-texturize has them; the whole input is
    its patch, overlapping by a third of its side; it takes no seed."""
    Image.fromarray(img).save(tmp / "in.png")
    overlap = min(img.shape[:2]) // 3
    # The plug-in returns nothing: its new image is the newest one (the first of the list).
    script = (
        f'(let* ((img (car (gimp-file-load RUN-NONINTERACTIVE "{tmp}/in.png" "in.png")))'
        " (d (car (gimp-image-get-active-drawable img)))"
        f" (r (gimp-plugin-texturize RUN-NONINTERACTIVE img d {size} {size} {overlap} 0))"
        " (new (vector-ref (cadr (gimp-image-list)) 0))"
        " (flat (car (gimp-image-flatten new))))"
        f' (gimp-file-save RUN-NONINTERACTIVE new flat "{tmp}/t.png" "t.png"))'
    )
    cmd = ["gimp-console-2.10", "-i", "-d", "-f", "-b", script, "-b", "(gimp-quit 0)"]
    subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    with Image.open(tmp / "t.png") as im:
        return np.asarray(im.convert("RGB"))


#: The peers' installs, from the registries at benchmark time: the commands, in turn.
EMBARK_INSTALL = [["cargo", "install", "--locked", "texture-synthesis-cli", "--version", "0.8.3"]]
TEXTURIZE_INSTALL = [
    ["apt-get", "update", "-qq"],
    ["apt-get", "install", "-y", "-qq", "--no-install-recommends", "gimp-texturize"],
]


def _install(name: str, commands: list[list[str]], minutes: float) -> str | None:
    """Run a peer's install commands; the reason it did not install, or None."""
    for cmd in commands:
        line = " ".join(cmd)
        exe = shutil.which(cmd[0]) or str(Path.home() / ".cargo/bin" / cmd[0])
        if not Path(exe).is_file():
            return f"{name}: skipped: {cmd[0]} not found, to run {line}"
        if cmd[0] == "apt-get" and os.geteuid() != 0:
            return f"{name}: skipped: not installed, and {line} needs root"
        print(f"{name}: {line} (at most {minutes:g} minutes)", flush=True)
        try:
            subprocess.run([exe, *cmd[1:]], check=True, capture_output=True, timeout=minutes * 60)
        except subprocess.TimeoutExpired:
            return f"{name}: skipped: {line} did not finish in {minutes:g} minutes"
        except subprocess.CalledProcessError as e:
            last = (e.stderr or b"").decode(errors="replace").strip().splitlines()[-1:] or ["?"]
            return f"{name}: skipped: {line} failed: {last[0]}"
    return None


def peers(
    tmp: Path, install_minutes: float
) -> tuple[dict[str, Callable[[Image8, int, int], Image8]], list[str]]:
    """The methods compared: btfquilt, the plain Efros-Freeman, and the peers that are installed
    or install now; the reasons of those skipped."""
    methods: dict[str, Callable[[Image8, int, int], Image8]] = {
        "btfquilt": btfquilt,
        "E-F": lambda img, size, seed: efros_freeman(img, size, seed=seed),
    }
    skipped = []
    for name, found, commands, run in (
        ("embark", lambda: _embark_exe().is_file(), EMBARK_INSTALL, embark),
        ("graphcut", _texturize_found, TEXTURIZE_INSTALL, texturize),
    ):
        reason = None if found() else _install(name, commands, install_minutes)
        if reason is None and not found():
            reason = f"{name}: skipped: not found after {' '.join(commands[-1])}"
        if reason:
            skipped.append(reason)
        else:
            methods[name] = functools.partial(run, tmp=tmp)
    return methods, skipped


# -- BTFs --------------------------------------------------------------------------------

#: Representative (view, light) pairs, (theta, phi) degrees: light from the side seen from
#: above, both oblique and facing, a grazing light seen obliquely.
PAIRS = {
    "view 0, light 45": ((0.0, 0.0), (45.0, 0.0)),
    "view 45, light 45": ((45.0, 180.0), (45.0, 0.0)),
    "view 60, light 75": ((60.0, 90.0), (75.0, 270.0)),
}


def btf_images(model: Any) -> dict[str, Image8]:
    """The sample at each of :data:`PAIRS`, as 8-bit sRGB with its 99th percentile at 0.9."""
    out = {}
    for name, (view, light) in PAIRS.items():
        img = np.maximum(render_pair(model, view, light), 0)
        out[name] = to_uint8(img, exposure=0.9 / max(float(np.percentile(img, 99)), 1e-6))
    return out


def btf_quality(
    seeds: list[int], stores: str, path_traced: bool, tmp: Path
) -> tuple[list[dict[str, Any]], list[tuple[str, list[tuple[str, Image8]]]]]:
    """Per material (64 -> 256, patch 32, synthesize's defaults): the seam ratio at each seed
    beside random tiling's, and on seed 0 the three metrics on the :data:`PAIRS` images."""
    names = [*MATERIALS, *([PREFIX + n for n in PATH_TRACED] if path_traced else [])]
    rows, sheet = [], []
    for name in names:
        if name.startswith(PREFIX):
            store, _ = path_traced_store(name[len(PREFIX) :], 64, stores)
            model = compress(open_btf(store), preset("paper"), progress=False)
        else:
            model = material(name, 64, tmp)
        ratios, random, maps = [], [], {}
        for seed in seeds:
            qm, _ = synthesize(model, (256, 256), PATCH, seed=seed, progress=False)
            rnd = random_tiling(model.size, (256, 256), PATCH, qm.meta["overlap"], seed=seed)
            ratios.append(btf_seam_ratio(model, qm, samples=None))
            random.append(btf_seam_ratio(model, rnd, samples=None))
            maps.setdefault("btfquilt", qm)
            maps.setdefault("random", rnd)
        row: dict[str, Any] = {
            "material": name,
            "seeds": seeds,
            "seam_ratio": [round(r, 3) for r in ratios],
            "seam_ratio_random": [round(r, 3) for r in random],
        }
        images = btf_images(model)
        for pair, img in images.items():
            for method, qm in maps.items():
                row[f"{method} {pair}"] = metrics(img, qm.apply(img))
        first = next(iter(images.values()))
        shown = [(f"input, {next(iter(PAIRS))}", first)]
        shown += [(f"{m}, seed {seeds[0]}", qm.apply(first)) for m, qm in maps.items()]
        rows.append(row)
        sheet.append((name, shown))
    return rows, sheet


def print_btf(rows: list[dict[str, Any]]) -> None:
    print("BTFs, 64 -> 256, patch 32: seam ratio per seed (target <= 1.5), random tiling's mean")
    for r in rows:
        worst = max(r["seam_ratio"])
        ratios = " ".join(f"{x:.2f}" for x in r["seam_ratio"])
        print(
            f"  {r['material']:<16} {ratios}  (max {worst:.2f}; random "
            f"{np.mean(r['seam_ratio_random']):.2f})"
        )
    print("BTFs, seed 0: a mean / p99, b, c on the view/light images (btfquilt | random tiling)")
    for r in rows:
        for pair in PAIRS:
            q, t = r[f"btfquilt {pair}"], r[f"random {pair}"]
            print(
                f"  {r['material']:<16} {pair:<18} {q['a_mean']:6.2f} / {q['a_p99']:6.2f} "
                f"{q['b']:5.2f} {q['c']:5.2f} | {t['a_mean']:6.2f} / {t['a_p99']:6.2f} "
                f"{t['b']:5.2f} {t['c']:5.2f}"
            )


# -- report --------------------------------------------------------------------------------


def contact_sheet(rows: list[tuple[str, list[tuple[str, Image8]]]], path: Path) -> None:
    cell, label = 256, 14
    cols = max(len(r[1]) for r in rows)
    sheet = Image.new("RGB", (cols * (cell + 4), len(rows) * (cell + label + 4)), "white")
    draw = ImageDraw.Draw(sheet)
    for r, (name, images) in enumerate(rows):
        for c, (what, img) in enumerate(images):
            x, y = c * (cell + 4), r * (cell + label + 4)
            draw.text((x + 2, y + 1), f"{name}: {what}", fill="black")
            sheet.paste(Image.fromarray(np.ascontiguousarray(img[:cell, :cell])), (x, y + label))
    sheet.save(path)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="256 only, seed 0")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--sizes", type=int, nargs="+", default=[256, 512])
    p.add_argument("--only", nargs="+", help="these inputs only (e.g. 'skimage gravel')")
    p.add_argument("--sheet", default="quality_sheet.png", help="the contact sheet PNG")
    p.add_argument("--btf-seeds", type=int, nargs="+", default=list(range(8)))
    p.add_argument("--no-btf", action="store_true", help="photographs only")
    p.add_argument("--stores", default="/tmp/btfcache", help="folder of the path-traced stores")
    p.add_argument("--no-path-traced", action="store_true", help="only the built-in materials")
    p.add_argument(
        "--install-minutes", type=float, default=20, help="time each peer's install may take"
    )
    a = p.parse_args()
    sizes, seeds = ([256], [0]) if a.quick else (a.sizes, a.seeds)
    inputs, skipped = load_inputs()
    if a.only:
        inputs = {k: v for k, v in inputs.items() if k in a.only}
    results: list[dict[str, Any]] = []
    sheet: list[tuple[str, list[tuple[str, Image8]]]] = []
    with tempfile.TemporaryDirectory() as tmpdir:
        methods, peer_skips = peers(Path(tmpdir), a.install_minutes)
        skipped += peer_skips
        for line in skipped:
            print(line)
        for name, img in inputs.items():
            shown: list[tuple[str, Image8]] = [(f"input {img.shape[1]}x{img.shape[0]}", img)]
            for size in sizes:
                for method, run in methods.items():
                    per_seed = []
                    for seed in seeds:
                        t = time.perf_counter()
                        out = run(img, size, seed)
                        seconds = time.perf_counter() - t
                        per_seed.append({**metrics(img, out), "seconds": seconds})
                        if size == sizes[0] and seed == seeds[0]:
                            shown.append((method, out))
                    mean = {k: float(np.mean([s[k] for s in per_seed])) for k in per_seed[0]}
                    results.append({"input": name, "size": size, "method": method, **mean})
            sheet.append((name, shown))
        btf_rows: list[dict[str, Any]] = []
        if not a.no_btf:
            btf_seeds = [0] if a.quick else a.btf_seeds
            btf_rows, btf_sheet = btf_quality(
                btf_seeds, a.stores, not a.no_path_traced, Path(tmpdir)
            )
            sheet += btf_sheet
    contact_sheet(sheet, Path(a.sheet))
    names = list(methods)
    head = f"{'input':<16} {'size':>4} " + " ".join(
        f"{m + ' a mean/p99':>20} {'b':>5} {'c':>5}" for m in names
    )
    print(head)
    by = {(r["input"], r["size"], r["method"]): r for r in results}
    for name in inputs:
        for size in sizes:
            cells = []
            for m in names:
                r = by[(name, size, m)]
                cells.append(
                    f"{r['a_mean']:>9.2f} / {r['a_p99']:>6.2f}  {r['b']:>5.2f} {r['c']:>5.2f}"
                )
            print(f"{name:<16} {size:>4} " + " ".join(f"{c:>32}" for c in cells))
    wins = {
        size: sum(
            by[(n, size, "btfquilt")]["a_mean"] <= by[(n, size, "E-F")]["a_mean"] for n in inputs
        )
        for size in sizes
    }
    print(f"btfquilt's mean (a) at most E-F's: {wins} of {len(inputs)}; seeds {seeds}")
    if btf_rows:
        print_btf(btf_rows)
    print(f"contact sheet: {a.sheet}")
    print(
        json.dumps(
            {"bench": "quality", "seeds": seeds, "skipped": skipped, "results": results,
             "btf": btf_rows}
        )
    )  # fmt: skip


if __name__ == "__main__":
    main()
