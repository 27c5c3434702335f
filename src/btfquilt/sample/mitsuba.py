"""Path-traced BTFs from Mitsuba 3 scenes: the general path of "3DCG software with a virtual
camera and a virtual light", with interreflection, the user's own geometry, BSDFs and textures.

The scene conventions (docs/mitsuba.md): the patch that becomes the BTF is the square
[-1, 1]^2 of the plane z = 0, z the normal, x along the columns (left to right) and y up the
image (row 0 on top): the tangent frame of the store. A scene holds shapes (with their BSDFs,
textures and media) and nothing else; btfquilt adds the sensor, the light and the integrator.

- **Views** are orthographic and rectified: the sensor's transform shears its image plane onto
  z = 0, so texel (row, col) shows the same point of the reference plane from every view (its
  rays leave from above the scene along -view and cross z = 0 at the texel's centre).
- **Lights** are directional emitters of unit irradiance normal to their direction, so a value
  is the store's (radiance under unit irradiance, the cosine included): a white Lambertian
  plane reads cos(theta_l) / pi.
- The scene is loaded once. ``scalar_rgb`` (and ``volpath``) change only the two transforms
  per (view, light) pair (``mi.traverse``) and call ``mi.render``; the vectorized variants
  render a view's lights in one launch of a kernel of their own (``_mitsuba_kernel``), the
  ray setup the same. Every image or launch has a seed of its own, derived from the run's seed
  and the indices, so a resumed run writes the values an uninterrupted one would have.

Mitsuba is imported on first use, in the variant chosen by :func:`choose_variant`.
"""

from __future__ import annotations

import glob
import json
import os
import re
import shutil
import warnings
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._atomic import atomic_file
from .._progress import progress_counter
from ..btf import BTFWriter
from ..directions import DirectionSet
from ..errors import BtfquiltError, BtfquiltWarning
from .materials import MaterialMaps, make_material

__all__ = [
    "DEFAULT_MAX_DEPTH",
    "DEFAULT_SPP",
    "INTEGRATORS",
    "VARIANTS",
    "MitsubaGonioreflectometer",
    "RenderSettings",
    "choose_variant",
    "material_scene",
    "partial_path",
    "render_mitsuba",
    "scene_from_file",
]

F32 = NDArray[np.float32]

#: Samples per pixel: the benchmark's noise per spp (CHANGELOG, Measurements) sets it.
DEFAULT_SPP = 16
#: Bounces of the path tracer: with albedos below 0.9, light after this many is negligible.
DEFAULT_MAX_DEPTH = 6
INTEGRATORS = ("path", "volpath", "direct")
VARIANTS = ("auto", "cuda_ad_rgb", "llvm_ad_rgb", "scalar_rgb")
#: Roughness levels of a built-in material: Mitsuba's rough plastic takes one GGX alpha, so the
#: mesh is split into this many groups of similar alpha.
ALPHA_LEVELS = 8
#: Slots of one launch of the wavefront kernel (light x texel x sample, each 3 floats), which
#: bound its memory; more lights are rendered in several launches.
MAX_SLOTS = 1 << 24
PARTIAL_FORMAT = "btfquilt-partial-render"
PARTIAL_VERSION = 1
#: Dr.Jit's LLVM backend needs LLVM 16 or newer (Debian's 15 aborts in it).
MIN_LLVM = 16


@dataclass(frozen=True)
class RenderSettings:
    """What sets the values of a Mitsuba render besides the scene and the directions."""

    spp: int = DEFAULT_SPP
    max_depth: int = DEFAULT_MAX_DEPTH
    integrator: str = "path"
    seed: int = 0

    def check(self) -> None:
        if not 1 <= self.spp <= 1 << 16:
            raise BtfquiltError(f"expected 1 to 65536 samples, got {self.spp}", field="--spp")
        if not (self.max_depth == -1 or 1 <= self.max_depth <= 1024):
            raise BtfquiltError(
                f"expected 1 to 1024 bounces, or -1 for no limit, got {self.max_depth}",
                field="--max-depth",
            )
        if self.integrator not in INTEGRATORS:
            raise BtfquiltError(
                f"unknown integrator {self.integrator!r}; expected one of {', '.join(INTEGRATORS)}",
                field="--integrator",
            )


# -- the variant -------------------------------------------------------------------------------


def _llvm_version(path: str) -> int:
    m = re.search(r"LLVM-(\d+)", os.path.basename(path)) or re.search(r"llvm-(\d+)", path)
    return int(m[1]) if m else 0


def find_llvm() -> str | None:
    """A libLLVM that Dr.Jit's LLVM backend works with: ``DRJIT_LIBLLVM_PATH`` if set, else the
    newest of version :data:`MIN_LLVM` or later in the usual places (Debian's ``libllvm19``)."""
    given = os.environ.get("DRJIT_LIBLLVM_PATH")
    if given:
        return given
    found = glob.glob("/usr/lib/*/libLLVM-[0-9]*.so*") + glob.glob(
        "/usr/lib/llvm-*/lib/libLLVM*.so*"
    )
    found += glob.glob("/usr/lib/libLLVM-[0-9]*.so*") + glob.glob("/usr/lib64/libLLVM-[0-9]*.so*")
    good = sorted((v, p) for p in found if (v := _llvm_version(p)) >= MIN_LLVM)
    return good[-1][1] if good else None


def _has_cuda() -> bool:
    import ctypes.util

    return ctypes.util.find_library("cuda") is not None or os.path.exists("/dev/nvidia0")


def choose_variant(requested: str = "auto") -> Any:
    """Set Mitsuba's variant and return the module. ``auto``: ``cuda_ad_rgb`` on a GPU, else
    ``llvm_ad_rgb`` where a usable LLVM is found, else ``scalar_rgb`` with a one-line warning.
    A variant asked for by name that cannot run here is an error."""
    if requested not in VARIANTS:
        raise BtfquiltError(
            f"unknown variant {requested!r}; expected one of {', '.join(VARIANTS)}",
            field="--variant",
        )
    llvm = find_llvm()
    if llvm is not None and "DRJIT_LIBLLVM_PATH" not in os.environ:
        os.environ["DRJIT_LIBLLVM_PATH"] = llvm  # read by Dr.Jit when its LLVM backend starts
    try:
        import mitsuba as mi
    except ImportError:
        raise BtfquiltError(
            "the Mitsuba renderer needs the mitsuba package: pip install 'btfquilt[mitsuba]'",
            field="--renderer",
        ) from None
    if requested == "llvm_ad_rgb" and llvm is None:
        raise BtfquiltError(
            f"needs LLVM {MIN_LLVM} or newer (Debian: apt-get install libllvm19, or set "
            "DRJIT_LIBLLVM_PATH); scalar_rgb runs everywhere",
            field="--variant",
        )
    if requested == "cuda_ad_rgb" and not _has_cuda():
        raise BtfquiltError("needs an NVIDIA GPU and its driver", field="--variant")
    order = (
        [requested]
        if requested != "auto"
        else [
            v for v, ok in (("cuda_ad_rgb", _has_cuda()), ("llvm_ad_rgb", llvm is not None)) if ok
        ]
        + ["scalar_rgb"]
    )
    for variant in order:
        try:
            mi.set_variant(variant)
            if variant != "scalar_rgb":
                mi.Float([1.0, 2.0]).numpy()  # starts the backend: fails here, not mid-run
        except Exception:
            if requested != "auto":
                raise BtfquiltError(
                    f"Mitsuba's {variant} does not start on this machine; scalar_rgb runs "
                    "everywhere",
                    field="--variant",
                ) from None
            continue
        if requested == "auto" and variant == "scalar_rgb":
            warnings.warn(
                BtfquiltWarning(
                    f"no GPU and no LLVM {MIN_LLVM}+ found (Debian: apt-get install libllvm19): "
                    "rendering with Mitsuba's scalar_rgb, several times slower"
                ),
                stacklevel=2,
            )
        return mi
    raise AssertionError("scalar_rgb always starts")  # pragma: no cover


# -- scenes ------------------------------------------------------------------------------------


def _matrix(mi: Any, m: NDArray[np.float64]) -> Any:
    rows = m.tolist()
    return mi.ScalarTransform4f(rows) if mi.variant().startswith("scalar") else mi.Transform4f(rows)


def sensor_matrix(view: NDArray[np.float64], top: float) -> NDArray[np.float64]:
    """The orthographic sensor's to_world for ``view``: its film's x and y span the patch
    (Mitsuba's camera x points left, y up, its rays go along +z), its rays go along -view and
    leave from the height ``top`` above the point of z = 0 they reach."""
    v = np.asarray(view, np.float64)
    vz = max(float(v[2]), 1e-6)
    m = np.eye(4)
    m[:3, 0] = (-1.0, 0.0, 0.0)
    m[:3, 1] = (0.0, 1.0, 0.0)
    m[:3, 2] = -v
    m[:3, 3] = (top * v[0] / vz, top * v[1] / vz, top)
    return m


def light_matrix(light: NDArray[np.float64]) -> NDArray[np.float64]:
    """A directional emitter's to_world: it shines along its local +z, i.e. along -light."""
    z = -np.asarray(light, np.float64)
    up = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = x, np.cross(z, x), z
    return m


@dataclass
class Scene:
    """Shapes ready for :class:`MitsubaGonioreflectometer`: Mitsuba objects or dicts by id, the
    texels per side, the z range of the geometry and where they came from (for messages)."""

    shapes: dict[str, Any]
    size: int
    z_range: tuple[float, float]
    source: str
    differences: str = ""


def _bitmap(mi: Any, a: NDArray[np.float64]) -> dict[str, Any]:
    data = np.ascontiguousarray(a if a.ndim == 3 else a[..., None], dtype=np.float32)
    return {
        "type": "bitmap",
        "bitmap": mi.Bitmap(data),
        "raw": True,  # linear values, no colour conversion
        "filter_type": "bilinear",
        "wrap_mode": "repeat",  # periodic, as the built-in materials
    }


def _film_f0(maps: MaterialMaps) -> NDArray[np.float64]:
    """The thin film's reflectance at normal incidence as linear sRGB, where there is one."""
    from .thinfilm import WAVELENGTHS, XYZ_TO_SRGB, cie_xyz, film_reflectance

    film = maps.film > 0
    f0 = np.array(maps.f0, dtype=np.float64)
    if film.any():
        spectrum = film_reflectance(
            maps.film[film][:, None], 1.0, WAVELENGTHS[None, :], maps.film_ior, maps.substrate_ior
        )
        cmf = cie_xyz(WAVELENGTHS) @ XYZ_TO_SRGB.T
        f0[film] = np.clip(spectrum @ cmf / cmf.sum(axis=0), 0.0, 1.0)
    return f0


def _diffuse_at_normal(mi: Any, plastic: dict[str, Any]) -> float:
    """The diffuse part of a rough plastic's f_r at normal incidence, per unit of albedo."""
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(0.0, 0.0, 1.0)
    si.sh_frame = mi.Frame3f(mi.Vector3f(0.0, 0.0, 1.0))
    ctx, wo = mi.BSDFContext(), mi.Vector3f(0.0, 0.0, 1.0)
    one, zero = (
        float(
            np.asarray(
                mi.load_dict({**plastic, "diffuse_reflectance": {"type": "rgb", "value": v}}).eval(
                    ctx, si, wo
                )
            ).ravel()[0]
        )
        for v in (1.0, 0.0)
    )
    return one - zero


def material_scene(
    mi: Any, maps: MaterialMaps, *, max_theta_deg: float = 75.0, name: str = "material"
) -> Scene:
    """A built-in material as Mitsuba shapes: its heightfield a displaced grid mesh (a vertex
    at each texel centre, heights in texels of 2 / size each, the mean height at z = 0, as the
    built-in sampler's reference plane), repeated around the patch as far as rays at
    ``max_theta_deg`` travel through the relief; albedo (and F0) as bilinear textures.

    BSDFs: ``roughplastic`` (GGX; one alpha per shape, so the mesh is split into
    :data:`ALPHA_LEVELS` groups of similar alpha; the index of refraction from the mean F0)
    where there is no film; over a thin film (the beetle), a blend of a Lambertian base and a
    ``roughconductor`` with the film's colour at normal incidence (no shift of colour with
    angle).
    """
    h_px = np.asarray(maps.height, np.float64)
    n_rows, n_cols = h_px.shape
    if n_rows != n_cols:
        raise BtfquiltError(f"expected a square sample, got {n_rows} x {n_cols}", field="size")
    n = n_cols
    texel = 2.0 / n
    relief = float(h_px.max() - h_px.min())
    reach = relief * np.tan(np.radians(min(max_theta_deg, 85.0)))
    pad = int(np.clip(np.ceil(reach) + 2, 2, 4 * n))
    h = np.pad(h_px - h_px.mean(), pad, mode="wrap") * texel
    alpha = np.pad(maps.roughness, pad, mode="wrap")
    m = n + 2 * pad
    idx = np.arange(m) - pad  # texel index of each grid line (beyond the patch: repeats)
    rows, cols = np.meshgrid(idx, idx, indexing="ij")
    x = -1.0 + (cols + 0.5) * texel
    y = 1.0 - (rows + 0.5) * texel
    pos = np.stack([x, y, h], axis=-1).reshape(-1, 3)
    # Normals by central differences (one-sided at the grid's border).
    dz_dx = np.gradient(h, texel, axis=1)
    dz_dy = -np.gradient(h, texel, axis=0)
    nrm = np.stack([-dz_dx, -dz_dy, np.ones_like(h)], axis=-1)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    # Bitmap row 0 is v = 0; a texel centre is at ((col + 0.5) / n, (row + 0.5) / n).
    uv = np.stack([(cols + 0.5) / n, (rows + 0.5) / n], axis=-1).reshape(-1, 2)
    k = np.arange(m * m).reshape(m, m)
    a, b, c, d = k[1:, :-1], k[1:, 1:], k[:-1, 1:], k[:-1, :-1]  # counter-clockwise from above
    faces = np.concatenate(
        [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
    )
    face_alpha = alpha.reshape(-1)[faces].mean(axis=1)

    film = bool((maps.film > 0).any())
    f0 = _film_f0(maps)
    if film:
        levels = np.zeros(len(faces), dtype=np.int64)
        bsdfs = [
            {
                "type": "blendbsdf",
                "weight": 0.5,
                "a": {"type": "diffuse", "reflectance": _bitmap(mi, 2.0 * maps.albedo)},
                "b": {
                    "type": "roughconductor",
                    "material": "none",
                    "distribution": "ggx",
                    "alpha": _bitmap(mi, maps.roughness),
                    "specular_reflectance": _bitmap(mi, 2.0 * f0),
                },
            }
        ]
        differences = (
            "thin film as a rough conductor of the film's colour at normal incidence over a "
            "Lambertian base: no shift of colour with angle"
        )
    else:
        lo, hi = float(face_alpha.min()), float(face_alpha.max())
        if hi - lo < 1e-4:
            levels = np.zeros(len(faces), dtype=np.int64)
        else:
            edges = np.geomspace(lo, hi, ALPHA_LEVELS + 1)[1:-1]
            levels = np.searchsorted(edges, face_alpha)
        mean_f0 = float(np.clip(f0.mean(), 1e-4, 0.25))
        eta = (1.0 + np.sqrt(mean_f0)) / (1.0 - np.sqrt(mean_f0))
        # The built-in's diffuse term at normal incidence, per unit of albedo.
        target = (1.0 - mean_f0) * (28.0 / 23.0 / np.pi) * (1.0 - 0.5**5) ** 2
        bsdfs = []
        for g in range(int(levels.max()) + 1):
            a_g = float(face_alpha[levels == g].mean()) if (levels == g).any() else lo
            plastic = {
                "type": "roughplastic",
                "distribution": "ggx",
                "alpha": a_g,
                "int_ior": float(eta),
                "ext_ior": 1.0,
                "nonlinear": False,
            }
            # Mitsuba's rough plastic holds back the light its coat reflects inside: scaled so
            # that its diffuse term is the built-in's at normal incidence.
            scale = target / _diffuse_at_normal(mi, plastic)
            bsdfs.append({**plastic, "diffuse_reflectance": _bitmap(mi, scale * maps.albedo)})
        differences = (
            f"rough plastic: GGX alpha in {len(bsdfs)} levels, one index of refraction "
            f"({eta:.3f}), Mitsuba's diffuse layer (scaled to the built-in's at normal "
            "incidence, brighter towards grazing) in place of the built-in's"
        )
    shapes: dict[str, Any] = {}
    for g, bsdf in enumerate(bsdfs):
        sel = faces[levels == g]
        if len(sel) == 0:
            continue
        used, inverse = np.unique(sel, return_inverse=True)
        props = mi.Properties()
        props["bsdf"] = mi.load_dict(bsdf)
        mesh = mi.Mesh(
            f"{name}-{g}",
            len(used),
            len(sel),
            props=props,
            has_vertex_normals=True,
            has_vertex_texcoords=True,
        )
        p = mi.traverse(mesh)
        p["vertex_positions"] = pos[used].astype(np.float32).ravel()
        p["vertex_normals"] = nrm.reshape(-1, 3)[used].astype(np.float32).ravel()
        p["vertex_texcoords"] = uv[used].astype(np.float32).ravel()
        p["faces"] = inverse.reshape(-1, 3).astype(np.uint32).ravel()
        p.update()
        shapes[f"patch_{g}"] = mesh
    return Scene(shapes, n, (float(h.min()), float(h.max())), name, differences)


def _check_xml(path: Path) -> None:
    """Refuse what is not a Mitsuba 3 scene before Mitsuba reads it, in our words: not XML, no
    ``<scene>`` root, or elements that btfquilt adds itself."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        line = e.position[0] if e.position else "?"
        raise BtfquiltError(f"not well-formed XML (line {line})", path=path) from None
    except OSError as e:
        raise BtfquiltError(f"cannot read it ({e.strerror or 'error'})", path=path) from None
    if root.tag != "scene":
        raise BtfquiltError(
            f"expected a Mitsuba 3 scene (a <scene> root), got <{root.tag}>", path=path
        )
    for tag, what in (
        ("sensor", "the sensor"),
        ("emitter", "the light"),
        ("integrator", "the integrator"),
    ):
        if root.find(tag) is not None:
            raise BtfquiltError(
                f"has an <{tag}>; btfquilt adds {what} itself (docs/mitsuba.md): remove it",
                path=path,
                field=tag,
            )


def scene_from_file(mi: Any, path: str | os.PathLike[str], size: int) -> Scene:
    """A user's Mitsuba 3 scene (XML) as shapes, checked against the conventions: it loads, has
    no sensor, emitter (nor emitting shape) or integrator of its own, and its geometry covers
    the patch [-1, 1]^2 of z = 0."""
    path = Path(path)
    if not path.is_file():
        raise BtfquiltError("no such scene file", path=path, field="--scene")
    _check_xml(path)
    try:
        loaded = mi.load_file(str(path))
    except Exception:  # Mitsuba raises RuntimeError with its parser's text
        raise BtfquiltError(
            "does not load as a Mitsuba 3 scene (an unknown plugin or parameter, a missing "
            "file it names, or a <scene version> Mitsuba 3 does not read)",
            path=path,
        ) from None
    own = (("sensor", len(loaded.sensors()) > 0), ("integrator", loaded.integrator() is not None))
    for what, there in own:
        if there:  # one brought in by an <include>, which the check above does not open
            raise BtfquiltError(
                f"has a {what} of its own; btfquilt adds it itself: remove it",
                path=path,
                field=what,
            )
    if len(loaded.emitters()) > 0:
        raise BtfquiltError(
            "has an emitting shape or an environment; btfquilt adds the light itself: remove it",
            path=path,
            field="emitter",
        )
    shapes = list(loaded.shapes())
    if not shapes:
        raise BtfquiltError("has no shapes", path=path)
    bbox = loaded.bbox()
    lo, hi = np.array(bbox.min, np.float64), np.array(bbox.max, np.float64)
    slack = 1e-4
    if lo[0] > -1 + slack or lo[1] > -1 + slack or hi[0] < 1 - slack or hi[1] < 1 - slack:
        raise BtfquiltError(
            f"its shapes span x {lo[0]:.3g} to {hi[0]:.3g}, y {lo[1]:.3g} to {hi[1]:.3g}; the "
            "patch is the square [-1, 1]^2 of z = 0 (docs/mitsuba.md)",
            path=path,
        )
    if not (lo[2] <= slack and hi[2] >= -slack) or not np.all(np.isfinite([*lo, *hi])):
        raise BtfquiltError(
            f"its shapes span z {lo[2]:.3g} to {hi[2]:.3g}; the reference plane z = 0 must lie "
            "within the relief (docs/mitsuba.md)",
            path=path,
        )
    named = {f"user_{i}": s for i, s in enumerate(shapes)}
    return Scene(named, size, (float(lo[2]), float(hi[2])), str(path))


# -- rendering ---------------------------------------------------------------------------------


class MitsubaGonioreflectometer:
    """Renders BTF images of a :class:`Scene` with Mitsuba: loaded once, then for each (view,
    light) only the sensor's and the emitter's transforms change."""

    def __init__(self, mi: Any, scene: Scene, settings: RenderSettings) -> None:
        settings.check()
        self.mi, self.settings, self.size = mi, settings, scene.size
        self.top = scene.z_range[1] + 1e-3 + 1e-3 * (scene.z_range[1] - scene.z_range[0])
        integrator: dict[str, Any] = {"type": settings.integrator}
        if settings.integrator != "direct":
            integrator["max_depth"] = settings.max_depth
        n = scene.size
        self.scene = mi.load_dict(
            {
                "type": "scene",
                "integrator": integrator,
                "sensor": {
                    "type": "orthographic",
                    "near_clip": 1e-4,
                    "far_clip": 1e5,
                    "to_world": mi.ScalarTransform4f(
                        sensor_matrix(np.array([0.0, 0.0, 1.0]), self.top).tolist()
                    ),
                    "film": {
                        "type": "hdrfilm",
                        "width": n,
                        "height": n,
                        "rfilter": {"type": "box"},  # a texel's footprint, no wider
                        "pixel_format": "rgb",
                        "component_format": "float32",
                    },
                    "sampler": {"type": "independent", "sample_count": settings.spp},
                },
                "light": {
                    "type": "directional",
                    "irradiance": {"type": "rgb", "value": 1.0},
                    "to_world": mi.ScalarTransform4f(
                        light_matrix(np.array([0.0, 0.0, 1.0])).tolist()
                    ),
                },
                **scene.shapes,
            }
        )
        self.params = mi.traverse(self.scene)

        # The vectorized variants render a view's lights in one launch (_mitsuba_kernel);
        # scalar_rgb, and volpath's media, go through mi.render an image at a time.
        self.wavefront = not str(mi.variant()).startswith("scalar") and settings.integrator in (
            "path",
            "direct",
        )
        self._kernel: Any = None
        if self.wavefront:
            from . import _mitsuba_kernel

            self._kernel = _mitsuba_kernel

    def seed(self, view: int, light: int) -> int:
        """The render seed of one (view, light) pair, or of a view's first light in a launch:
        from the run's seed and the indices alone."""
        state = np.random.SeedSequence([self.settings.seed, view, light]).generate_state(1)
        return int(state[0])

    def render_image(self, view: NDArray[np.float64], light: NDArray[np.float64], seed: int) -> F32:
        """One image (H, W, 3) seen from ``view`` under ``light`` (unit vectors), by mi.render."""
        mi = self.mi
        self.params["sensor.to_world"] = _matrix(mi, sensor_matrix(view, self.top))
        self.params["light.to_world"] = _matrix(mi, light_matrix(light))
        self.params.update()
        img = mi.render(self.scene, seed=seed, spp=self.settings.spp)
        return np.asarray(img, dtype=np.float32)[..., :3]

    def _launch(self, view: NDArray[np.float64], lights: NDArray[np.float64], seed: int) -> F32:
        """Images (len(lights), H, W, 3) from one launch of the wavefront kernel."""
        mi, k, n = self.mi, self._kernel, self.size
        dr = k.dr
        s = self.settings
        depth = 2 if s.integrator == "direct" else s.max_depth
        limit = depth if depth >= 0 else 1 << 30  # -1: Russian roulette alone ends paths
        vec = mi.Vector3f(*[mi.Float(lights[:, c].astype(np.float32)) for c in range(3)])
        out = k.trace_view(
            self.scene,
            n,
            s.spp,
            vec,
            len(lights),
            dr.opaque(mi.Vector3f, [float(c) for c in view]),
            dr.opaque(mi.Float, self.top),
            dr.opaque(mi.UInt32, seed),
            dr.opaque(mi.UInt32, limit),
        )
        rgb = np.stack([np.asarray(c, dtype=np.float32) for c in out], axis=-1)
        return rgb.reshape(len(lights), n, n, 3)

    def render_view(
        self, index: int, view: NDArray[np.float64], lights: DirectionSet, bar: Any = None
    ) -> F32:
        """Images seen from view ``index`` (direction ``view``) under each light: (L, H, W, 3)."""
        out = np.empty((len(lights), self.size, self.size, 3), dtype=np.float32)
        if not self.wavefront:
            for j, light in enumerate(lights.vectors):
                out[j] = self.render_image(view, light, self.seed(index, j))
                if bar is not None:
                    bar.update(1)
            return out
        per_launch = max(1, MAX_SLOTS // (self.size * self.size * self.settings.spp))
        for j in range(0, len(lights), per_launch):
            part = lights.vectors[j : j + per_launch]
            out[j : j + len(part)] = self._launch(view, part, self.seed(index, j))
            if bar is not None:
                bar.update(len(part))
        return out


# -- resumable runs ----------------------------------------------------------------------------


def partial_path(out: str | os.PathLike[str]) -> Path:
    """Where a run writing ``out`` keeps its finished views until the store is written:
    ``OUT.partial/`` beside it (see :func:`render_mitsuba`)."""
    out = Path(out)
    return out.with_name(out.name + ".partial")


def _view_file(folder: Path, i: int) -> Path:
    return folder / f"view-{i:05d}.npy"


def _read_marker(folder: Path) -> dict[str, Any] | None:
    f = folder / "partial.json"
    try:
        if f.is_symlink() or not f.is_file() or f.stat().st_size > 1 << 20:
            return None
        marker = json.loads(f.read_bytes())
    except (OSError, ValueError):
        return None
    if not isinstance(marker, dict) or marker.get("format") != PARTIAL_FORMAT:
        return None
    return marker


def _finished_views(folder: Path, n_views: int, shape: tuple[int, ...], dtype: str) -> list[int]:
    done = []
    for i in range(n_views):
        f = _view_file(folder, i)
        if f.is_file() and not f.is_symlink() and _load_view(f, shape, dtype) is not None:
            done.append(i)
    return done


def _load_view(f: Path, shape: tuple[int, ...], dtype: str) -> NDArray[Any] | None:
    """A finished view's array, or None where the file is not one (it is then rendered again)."""
    try:
        a = np.load(f, allow_pickle=False, mmap_mode="r")
    except (OSError, ValueError):
        return None
    if a.shape != shape or a.dtype != np.dtype(dtype):
        return None
    return a


def _differs(old: dict[str, Any], new: dict[str, Any]) -> str:
    for key in sorted(set(old) | set(new)):
        if old.get(key) != new.get(key):
            return f"{key} was {json.dumps(old.get(key))}, now {json.dumps(new.get(key))}"
    return ""


def render_mitsuba(
    out: str | os.PathLike[str],
    views: DirectionSet,
    lights: DirectionSet,
    *,
    material: str | None = None,
    scene_file: str | os.PathLike[str] | None = None,
    size: int = 64,
    material_seed: int = 0,
    settings: RenderSettings | None = None,
    variant: str = "auto",
    dtype: str = "float16",
    force: bool = False,
    resume: bool = False,
    progress: bool | None = None,
) -> dict[str, Any]:
    """Render a built-in ``material`` (or the scene in ``scene_file``) with Mitsuba into the
    store ``out``, a view at a time, resumably.

    Each finished view is kept in ``OUT.partial/`` (``view-NNNNN.npy``, written atomically, in
    the store's dtype) beside a ``partial.json`` that records everything that sets the values
    (scene, size, directions, spp, depth, integrator, seed, variant, dtype). Once every view is
    there, the store is written from them and the folder removed. If a run stops (Ctrl-C, a
    crash), ``resume=True`` continues from the views kept, refusing a folder made with other
    settings; without it an existing partial folder is refused, or with ``force`` removed and
    the run started over. Returns a summary (views rendered, views resumed, variant, seconds).
    """
    import time

    from .. import __version__

    settings = settings or RenderSettings()
    settings.check()
    if (material is None) == (scene_file is None):
        raise BtfquiltError("give a material or a scene file, not both", field="--scene")
    if not 8 <= size <= 4096:
        raise BtfquiltError(f"expected a size between 8 and 4096 texels, got {size}", field="size")
    out = Path(out)
    folder = partial_path(out)
    t0 = time.perf_counter()
    maps = None
    if material is not None:
        maps = make_material(material, size, material_seed)
        source: dict[str, Any] = {"material": material, "material_seed": material_seed}
    else:
        assert scene_file is not None
        raw = Path(scene_file)
        if not raw.is_file():
            raise BtfquiltError("no such scene file", path=raw, field="--scene")
        import hashlib

        source = {
            "scene": str(raw.resolve()),
            "scene_sha256": hashlib.sha256(raw.read_bytes()).hexdigest(),
        }
    job = {
        **source,
        "size": size,
        "views": {"name": views.name, "theta_phi_deg": np.round(views.degrees(), 9).tolist()},
        "lights": {"name": lights.name, "theta_phi_deg": np.round(lights.degrees(), 9).tolist()},
        **asdict(settings),
        "dtype": dtype,
    }
    mi = choose_variant(variant)
    chosen = str(mi.variant())
    job["variant"] = chosen  # the variants draw their random numbers differently
    shape = (len(lights), size, size, 3)
    if os.path.lexists(folder):
        marker = _read_marker(folder) if folder.is_dir() and not folder.is_symlink() else None
        if marker is None:
            raise BtfquiltError(
                "exists and is not a btfquilt partial render; refusing to touch it", path=folder
            )
        n_done = len(_finished_views(folder, len(views), shape, dtype))
        if resume:
            why = _differs(marker.get("job", {}), job)
            if why:
                raise BtfquiltError(
                    f"was started with other settings ({why}); run with those, or use --force "
                    "to start over",
                    path=folder,
                    field="--resume",
                )
        elif force:
            shutil.rmtree(folder)
        else:
            raise BtfquiltError(
                f"an interrupted run left {n_done} of {len(views)} views here; --resume "
                "continues it, --force starts over",
                path=folder,
            )
    if scene_file is not None:
        scene = scene_from_file(mi, scene_file, size)
    else:
        assert maps is not None and material is not None
        max_theta = float(np.degrees(max(views.theta.max(), lights.theta.max())))
        scene = material_scene(mi, maps, max_theta_deg=max_theta, name=material)
    gonio = MitsubaGonioreflectometer(mi, scene, settings)
    if not folder.exists():
        folder.mkdir()
        with atomic_file(folder / "partial.json", force=True) as tmp:
            tmp.write_text(
                json.dumps({"format": PARTIAL_FORMAT, "version": PARTIAL_VERSION, "job": job})
            )
    done = _finished_views(folder, len(views), shape, dtype)
    todo = [i for i in range(len(views)) if i not in set(done)]
    try:
        with progress_counter(
            len(todo) * len(lights), desc="mitsuba", unit="image", enabled=progress
        ) as bar:
            for i in todo:
                block = gonio.render_view(i, views.vectors[i], lights, bar)
                if not np.all(np.isfinite(block)):
                    raise BtfquiltError(f"view {i}: the renderer gave non-finite values", path=out)
                with atomic_file(_view_file(folder, i), force=True) as tmp:
                    with open(tmp, "wb") as f:
                        np.save(f, block.astype(dtype))
    except BaseException:
        if not _finished_views(folder, len(views), shape, dtype):
            shutil.rmtree(folder, ignore_errors=True)  # nothing to resume from
        raise
    provenance = {
        "tool": f"btfquilt {__version__}",
        "source": "mitsuba 3",
        "mitsuba": str(getattr(mi, "__version__", "")),
        "variant": chosen,
        **{k: v for k, v in source.items() if k != "scene"},
        **({"scene": Path(scene_file).name} if scene_file is not None else {}),
        "size": size,
        **asdict(settings),
        **({"differences": scene.differences} if scene.differences else {}),
    }
    with BTFWriter(
        out,
        views,
        lights,
        (size, size),
        name=material or Path(str(scene_file)).stem,
        provenance=provenance,
        dtype=dtype,
        force=force,
    ) as w:
        for i in range(len(views)):
            kept = _load_view(_view_file(folder, i), shape, dtype)
            if kept is None:
                raise BtfquiltError(
                    f"view {i}: its file was damaged while the run went on", path=folder
                )
            w.write_view(i, np.asarray(kept, dtype=np.float32))
    shutil.rmtree(folder, ignore_errors=True)
    return {
        "output": str(out),
        "variant": chosen,
        "rendered_views": len(todo),
        "resumed_views": len(done),
        "spp": settings.spp,
        "max_depth": settings.max_depth,
        "integrator": settings.integrator,
        "seconds": round(time.perf_counter() - t0, 3),
    }
