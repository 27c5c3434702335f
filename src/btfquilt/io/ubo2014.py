"""UBO2014 ``.btf`` files (University of Bonn): a truncated SVD per colour channel ("DFMF").

Layout, all little-endian (as written by Bonn's btflib, ``write_ubo_dfmf.m``)::

    signature     9 bytes "!DFMF08FC", then "R" when the file carries rotation matrices
    common header u32 size         bytes of this header, the size field itself included
                  u32 version
                  char[80] x 3     measurement setup, image sensor, light source (NUL-padded)
                  f32 pixels per mm, f32[3] RGB scale factor
                  version > 1:     u32 cosine flag (the light's cos(theta) is in the data)
                  version > 2:     u32 n, n bytes of measurement XML
                  version > 3:     u32 channel count, per channel u32 n and n bytes of name
                  (later versions add fields; ``size`` says how many bytes to skip)
    directions    u32 V; per view f32 theta, f32 phi (radians), u32 L, L x (f32 theta, f32 phi)
    image size    u32 width, u32 height
    rotations     ("R" files) u32 n, n x 3 x 3 f32
    DFMF          u32 components (the most of any channel), i32 colour model,
                  f32[3] colour mean, f32[3 x 3] colour transform (row-major)
    per channel   u8 scalar size (2 = half, 4 = float, 8 = double), u32 K, u32 rows, u32 cols,
                  K singular values, U (rows x K, row-major), S*V^T (cols x K, row-major)

with rows = V * L and cols = width * height. The value of channel c at view v, light l, pixel p is
``dot(U_c[v * L + l], SxV_c[p])``; p = y * width + x with y counted from the bottom: images are
stored bottom-up, and are flipped here so that row 0 is the top. The channels then pass through
the colour model (0 = RGB; 11 = log-luminance with chrominance over luminance, the UBO2014 files;
the other closed-form models of btflib's ``undecorrelate.m`` too) to linear RGB. When the cosine
flag is 0 the light's cos(theta) is multiplied in, so that values follow the dense container's
convention (radiance under unit irradiance normal to the light, cosine included).

Decoding is lazy: a view reads that view's rows of U, and only the rows of S*V^T of the asked
rectangle of texels, so a crop reads a small part of a multi-gigabyte file.

References
----------
.. [1] Weinmann, Gall, Klein, "Material classification based on training data synthesized using
   a BTF database", ECCV 2014.
.. [2] University of Bonn, btflib (MATLAB), read_ubo_dfmf.m, undecorrelate.m.
"""

from __future__ import annotations

import math
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from numpy.typing import NDArray

from ..btf import BTF
from ..directions import DirectionSet, from_theta_phi
from ..errors import BtfquiltError
from ._imageset import as_standard, source_name
from ._lazy import F32, IntArray, LazyArray

__all__ = ["COLOR_MODELS", "SIGNATURE", "Ubo2014Array", "Ubo2014Header", "open_ubo2014"]

SIGNATURE = b"!DFMF08FC"
#: Other Bonn signatures, recognised to say so.
OTHER_SIGNATURES = {
    b"!FMF12FCE": "FMF (full matrix factorization)",
    b"!FMF06FC": "FMF (full matrix factorization)",
    b"!PVF06FC": "PVF (per-view factorization)",
    b"!BDIF": "BDI (bidirectional image file)",
}
#: Colour models read: code -> description (btflib's undecorrelate.m).
COLOR_MODELS = {
    0: "RGB",
    1: "YUV",
    3: "PCA (colour mean and transform)",
    4: "YCoCg",
    9: "log(Y), U, V",
    10: "log(Y), log(U), log(V)",
    11: "log(Y), U/Y, V/Y",
    12: "log(RGB)",
}
#: The offset of the logarithms (btflib's drr_eps; not stored in the file).
LOG_EPS = 1e-5
_YUV_TO_RGB = np.array(
    [[1.0, 0.0, 1.13983], [1.0, -0.39465, -0.5806], [1.0, 2.03211, 0.0]], np.float32
)
_YCOCG_TO_RGB = np.array([[1.0, 1.0, -1.0], [1.0, 0.0, 1.0], [1.0, -1.0, -1.0]], np.float32)
_SCALARS: dict[int, np.dtype[Any]] = {2: np.dtype("<f2"), 4: np.dtype("<f4"), 8: np.dtype("<f8")}
_MAX_DIRECTIONS = 1 << 16
_MAX_EDGE = 1 << 16
#: Header versions whose fields are all known (a later one may add fields, skipped by size).
_KNOWN_VERSION = 4
#: Pixel matrices up to this many bytes of float32 are kept converted; larger ones per chunk.
_F32_CACHE_BYTES = 256 << 20
_CHUNK_PIXELS = 1 << 15
#: Decoded values per channel handled at once (a few lights of a view).
_CHUNK_VALUES = 1 << 21


@dataclass
class Channel:
    """Where one channel's factors lie in the file."""

    scalar: np.dtype[Any]
    components: int
    singular_offset: int
    direction_offset: int
    pixel_offset: int


@dataclass
class _Pixels:
    """Texel factors of a rectangle: (K, pixels) float32 when converted, else (pixels, K)."""

    factors: NDArray[Any]
    converted: bool


@dataclass
class Ubo2014Header:
    """Everything before the factor matrices, and where each matrix lies.

    Attributes
    ----------
    view_angles, light_angles : ndarray of shape (V, 2), (L, 2)
        (theta, phi) in radians as stored.
    width, height : int
    color_model : int
    color_mean : ndarray of shape (3,)
    color_matrix : ndarray of shape (3, 3)
    cosine_in_data : bool
    channels : list of Channel
    pixels_in_u : bool
        The transposed layout (U holds the pixels, S*V^T the directions).
    """

    path: Path
    signature: str
    version: int
    meta: dict[str, Any]
    cosine_in_data: bool
    view_angles: NDArray[np.float32]
    light_angles: NDArray[np.float32]
    width: int
    height: int
    rotations: int
    color_model: int
    color_mean: NDArray[np.float32]
    color_matrix: NDArray[np.float32]
    channels: list[Channel] = field(default_factory=list)
    pixels_in_u: bool = False


class _Cursor:
    """Reads fields in order from a file of known size; a short read names the field."""

    def __init__(self, f: BinaryIO, path: Path, size: int) -> None:
        self.f, self.path, self.size, self.pos = f, path, size, 0

    def left(self) -> int:
        return self.size - self.pos

    def take(self, n: int, what: str) -> bytes:
        if n > self.left():
            raise BtfquiltError(
                f"truncated: {what} needs {n} bytes at offset {self.pos}, {self.left()} left",
                path=self.path,
                field=what,
            )
        data = self.f.read(n)
        if len(data) != n:
            raise BtfquiltError(f"short read at offset {self.pos}", path=self.path, field=what)
        self.pos += n
        return data

    def skip(self, n: int, what: str) -> int:
        """Skip ``n`` bytes; return the offset they start at."""
        if n > self.left():
            raise BtfquiltError(
                f"truncated: {what} needs {n} bytes at offset {self.pos}, {self.left()} left",
                path=self.path,
                field=what,
            )
        start = self.pos
        self.pos += n
        self.f.seek(self.pos)
        return start

    def u32(self, what: str) -> int:
        return int(struct.unpack("<I", self.take(4, what))[0])

    def i32(self, what: str) -> int:
        return int(struct.unpack("<i", self.take(4, what))[0])

    def f32(self, n: int, what: str) -> NDArray[np.float32]:
        return np.frombuffer(self.take(4 * n, what), "<f4").astype(np.float32)

    def text(self, n: int, what: str) -> str:
        return self.take(n, what).split(b"\x00", 1)[0].decode("latin-1").strip()


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _common_header(c: _Cursor) -> tuple[int, dict[str, Any], bool, int]:
    """(version, metadata, cosine flag, channel count)."""
    start = c.pos
    size = c.u32("header.size")
    version = c.u32("header.version")
    if version < 1:
        raise BtfquiltError(
            f"header version {version}; expected 1 or later", path=c.path, field="header.version"
        )
    meta: dict[str, Any] = {
        "measurement_setup": c.text(80, "header.measurement_setup"),
        "image_sensor": c.text(80, "header.image_sensor"),
        "light_source": c.text(80, "header.light_source"),
        "pixels_per_mm": _finite(float(c.f32(1, "header.ppmm")[0])),
        "rgb_scale_factor": [_finite(float(x)) for x in c.f32(3, "header.rgb_scale_factor")],
    }
    cosine = bool(c.u32("header.cosine_flag")) if version > 1 else False
    if version > 2:
        n = c.u32("header.xml_size")
        c.skip(n, "header.xml")
        meta["xml_bytes"] = n
    channels = 3
    if version > 3:
        channels = c.u32("header.channel_count")
        if channels > 64:
            raise BtfquiltError(f"{channels} channels", path=c.path, field="header.channel_count")
        names = []
        for i in range(channels):
            n = c.u32(f"header.channel_names[{i}]")
            names.append(c.text(n, f"header.channel_names[{i}]"))
        meta["channel_names"] = names
    read = c.pos - start
    if read != size and not (version > _KNOWN_VERSION and size > read):
        raise BtfquiltError(
            f"the common header says it is {size} bytes, but its version-{version} fields take "
            f"{read}",
            path=c.path,
            field="header.size",
        )
    if size > read:
        c.skip(size - read, "header (fields of a later version)")
    return version, meta, cosine, channels


def _angles(c: _Cursor) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """View angles (V, 2) and the one light list (L, 2) shared by every view."""
    nv = c.u32("views.count")
    if nv == 0 or nv > _MAX_DIRECTIONS or 12 * nv > c.left():
        raise BtfquiltError(
            f"{nv} views; expected 1 to {_MAX_DIRECTIONS} that fit in the file",
            path=c.path,
            field="views.count",
        )
    views = np.empty((nv, 2), np.float32)
    lights: NDArray[np.float32] | None = None
    for v in range(nv):
        views[v] = c.f32(2, f"views[{v}].theta_phi")
        nl = c.u32(f"views[{v}].light_count")
        if lights is not None and nl != len(lights):
            raise BtfquiltError(
                f"view {v} has {nl} lights but view 0 has {len(lights)}: the dense container "
                "needs one light list for every view",
                path=c.path,
                field=f"views[{v}].light_count",
            )
        if nl == 0 or nl > _MAX_DIRECTIONS or 8 * nl > c.left():
            raise BtfquiltError(
                f"{nl} lights; expected 1 to {_MAX_DIRECTIONS} that fit in the file",
                path=c.path,
                field=f"views[{v}].light_count",
            )
        these = c.f32(2 * nl, f"views[{v}].lights").reshape(nl, 2)
        if lights is None:
            lights = these
        elif not np.allclose(these, lights, atol=1e-6, equal_nan=True):
            raise BtfquiltError(
                f"view {v} lists other light directions than view 0: the dense container needs "
                "one light list for every view",
                path=c.path,
                field=f"views[{v}].lights",
            )
    assert lights is not None
    return views, lights


def _direction_set(angles: NDArray[np.float32], path: Path, what: str) -> DirectionSet:
    theta, phi = angles[:, 0].astype(np.float64), angles[:, 1].astype(np.float64)
    bad = ~(np.isfinite(theta) & np.isfinite(phi)) | (theta < -1e-6) | (theta > np.pi / 2 + 1e-4)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise BtfquiltError(
            f"direction {i}: theta {theta[i]!r}, phi {phi[i]!r} radians; expected finite, theta "
            "in [0, pi/2]",
            path=path,
            field=what,
        )
    try:
        d = DirectionSet("measured", from_theta_phi(np.clip(theta, 0.0, np.pi / 2), phi))
    except BtfquiltError as e:
        raise BtfquiltError(str(e), path=path, field=what) from None
    return as_standard(d)


def _parse(c: _Cursor, rotations: bool) -> Ubo2014Header:
    """Everything after the signature (9 bytes, 10 with rotations)."""
    path = c.path
    c.skip(10 if rotations else 9, "signature")
    version, meta, cosine, nchannels = _common_header(c)
    views, lights = _angles(c)
    width, height = c.u32("width"), c.u32("height")
    if not (0 < width <= _MAX_EDGE and 0 < height <= _MAX_EDGE):
        raise BtfquiltError(
            f"image of {width}x{height} texels; expected 1 to {_MAX_EDGE} per edge",
            path=path,
            field="width/height",
        )
    nrot = 0
    if rotations:
        nrot = c.u32("rotations.count")
        c.skip(36 * nrot, "rotations")
    c.u32("components")
    model = c.i32("color_model")
    if model not in COLOR_MODELS:
        raise BtfquiltError(
            f"colour model {model} is not supported; read are "
            + ", ".join(f"{k} ({v})" for k, v in COLOR_MODELS.items()),
            path=path,
            field="color_model",
        )
    mean = c.f32(3, "color_mean")
    matrix = c.f32(9, "color_matrix").reshape(3, 3)
    if model == 3 and not (np.all(np.isfinite(mean)) and np.all(np.isfinite(matrix))):
        raise BtfquiltError("non-finite PCA colour transform", path=path, field="color_matrix")
    if nchannels != 3:
        raise BtfquiltError(
            f"{nchannels} channels; only 3-channel colour files are read",
            path=path,
            field="header.channel_count",
        )
    nv, nl, npix = len(views), len(lights), width * height
    hdr = Ubo2014Header(
        path,
        (SIGNATURE + (b"R" if rotations else b"")).decode(),
        version,
        meta,
        cosine,
        views,
        lights,
        width,
        height,
        nrot,
        model,
        mean,
        matrix,
    )
    for ch in range(nchannels):
        what = f"channel[{ch}]"
        s = c.take(1, f"{what}.scalar_size")[0]
        if s not in _SCALARS:
            raise BtfquiltError(
                f"scalar size {s}; expected 2 (half), 4 (float) or 8 (double)",
                path=path,
                field=f"{what}.scalar_size",
            )
        k, rows, cols = c.u32(f"{what}.K"), c.u32(f"{what}.rows"), c.u32(f"{what}.cols")
        if k == 0:
            raise BtfquiltError("0 components", path=path, field=f"{what}.K")
        if (rows, cols) == (nv * nl, npix):
            transposed = False
        elif (rows, cols) == (npix, nv * nl):
            transposed = True
        else:
            raise BtfquiltError(
                f"U is {rows} x {k} and S*V^T {cols} x {k}; expected {nv * nl} rows "
                f"(views x lights = {nv} x {nl}) and {npix} columns (width x height = "
                f"{width} x {height})",
                path=path,
                field=f"{what}.rows/cols",
            )
        if ch and transposed != hdr.pixels_in_u:
            raise BtfquiltError("channels disagree on the layout", path=path, field=what)
        hdr.pixels_in_u = transposed
        sv = c.skip(k * s, f"{what}.singular_values")
        u = c.skip(rows * k * s, f"{what}.U")
        sxv = c.skip(cols * k * s, f"{what}.SxV")
        d, p = (sxv, u) if transposed else (u, sxv)
        hdr.channels.append(Channel(_SCALARS[s], k, sv, d, p))
    if c.left():
        raise BtfquiltError(
            f"{c.left()} bytes after the last matrix; the sizes in the file do not add up",
            path=path,
            field="size",
        )
    return hdr


def read_header(path: str | os.PathLike[str]) -> Ubo2014Header:
    """Parse a UBO2014 file's header and locate its factor matrices, checking every size.

    Raises
    ------
    BtfquiltError
        Wrong signature, truncated, a header size that does not match its fields, views with
        different light lists, matrix sizes that do not match the directions and image size,
        an unknown colour model or scalar size, or bytes after the last matrix.
    """
    path = Path(path)
    try:
        f = open(path, "rb")
    except OSError as e:
        raise BtfquiltError(f"cannot open ({e.strerror or e})", path=path) from None
    with f:
        size = os.fstat(f.fileno()).st_size
        head = f.read(10)
        if not head.startswith(SIGNATURE):
            other = next((v for k, v in OTHER_SIGNATURES.items() if head.startswith(k)), None)
            if other:
                raise BtfquiltError(
                    f"a Bonn {other} file; only DFMF (UBO2014, signature !DFMF08FC) is read",
                    path=path,
                    field="signature",
                )
            raise BtfquiltError(
                f"wrong magic {head[:10]!r}; expected {SIGNATURE.decode()!r} (a UBO2014 file)",
                path=path,
                field="signature",
            )
        rotations = head[9:10] == b"R"
        try:
            return _parse(_Cursor(f, path, size), rotations)
        except BtfquiltError as first:
            if not rotations:
                raise
            try:  # the "R" may instead be the first byte of a file without rotations
                return _parse(_Cursor(f, path, size), False)
            except BtfquiltError:
                raise first from None


class Ubo2014Array(LazyArray):
    """The decoded values of a UBO2014 file, (V, L, H, W, 3) linear RGB, read as indexed.

    Direction factors (U) are loaded whole on first use (small: views x lights x K); texel
    factors (S*V^T) only for the rectangle asked, and kept for the next view of it.
    """

    def __init__(self, header: Ubo2014Header) -> None:
        h = header
        super().__init__((len(h.view_angles), len(h.light_angles), h.height, h.width, 3))
        self.header = h
        self._dirs: list[NDArray[np.float32]] | None = None
        # (rectangle, its texel factors): one attribute, so that threads see a consistent pair.
        self._pixels: tuple[tuple[int, int, int, int], list[_Pixels]] | None = None
        cos = np.cos(h.light_angles[:, 0].astype(np.float64))
        self._cosine = None if h.cosine_in_data else np.clip(cos, 0.0, 1.0).astype(np.float32)

    def _fail(self, what: str, message: str) -> BtfquiltError:
        return BtfquiltError(message, path=self.header.path, field=what)

    def _matrix(self, f: BinaryIO, ch: Channel, offset: int, rows: int, what: str) -> np.ndarray:
        f.seek(offset)
        n = rows * ch.components * ch.scalar.itemsize
        data = f.read(n)
        if len(data) != n:
            raise self._fail(what, "truncated (the file changed since it was opened?)")
        a = np.frombuffer(data, ch.scalar).reshape(rows, ch.components)
        if not np.all(np.isfinite(a)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(a), axis=1))[0])
            raise self._fail(what, f"non-finite values (NaN or inf), first in row {bad}")
        return a

    def _direction_factors(self, f: BinaryIO) -> list[NDArray[np.float32]]:
        if self._dirs is None:
            nvl = self.shape[0] * self.shape[1]
            dirs = []
            for i, ch in enumerate(self.header.channels):
                self._matrix(f, ch, ch.singular_offset, 1, f"channel[{i}].singular_values")
                name = "S*V^T" if self.header.pixels_in_u else "U"
                a = self._matrix(f, ch, ch.direction_offset, nvl, f"channel[{i}].{name}")
                with np.errstate(all="ignore"):
                    a = a.astype(np.float32)
                if not np.all(np.isfinite(a)):
                    raise self._fail(f"channel[{i}].{name}", "values beyond float32's range")
                dirs.append(a)
            self._dirs = dirs
        return self._dirs

    def _pixel_factors(self, f: BinaryIO, rows: slice, cols: slice) -> list[_Pixels]:
        """Per channel, the texel factors of the rectangle, (h * w, K), rows top-down."""
        window = (rows.start, rows.stop, cols.start, cols.stop)
        cached = self._pixels
        if cached is not None and cached[0] == window:
            return cached[1]
        h, w = self.header.height, self.header.width
        out = []
        for i, ch in enumerate(self.header.channels):
            name = f"channel[{i}].{'U' if self.header.pixels_in_u else 'S*V^T'}"
            row_bytes = ch.components * ch.scalar.itemsize
            y0, y1 = h - rows.stop, h - rows.start  # file rows, counted from the bottom
            if cols.start == 0 and cols.stop == w:
                a = self._matrix(f, ch, ch.pixel_offset + y0 * w * row_bytes, (y1 - y0) * w, name)
                a = a.reshape(y1 - y0, w, ch.components)[::-1].reshape(-1, ch.components)
            else:
                n = cols.stop - cols.start
                start = ch.pixel_offset + cols.start * row_bytes
                a = np.concatenate(
                    [
                        self._matrix(f, ch, start + y * w * row_bytes, n, name)
                        for y in range(y1 - 1, y0 - 1, -1)
                    ]
                )
            f32_bytes = a.shape[0] * a.shape[1] * 4 * len(self.header.channels)
            if f32_bytes <= _F32_CACHE_BYTES:  # convert once, (K, pixels) for the product
                with np.errstate(all="ignore"):  # beyond float32: inf, refused after decoding
                    out.append(_Pixels(np.ascontiguousarray(a.T, dtype=np.float32), True))
            else:  # keep the file's scalars, convert chunk by chunk
                out.append(_Pixels(a, False))
        self._pixels = (window, out)
        return out

    @staticmethod
    def _product(d: NDArray[np.float32], p: _Pixels, out: NDArray[np.float32]) -> None:
        """out (n, pixels) = d (n, K) @ (texel factors)^T."""
        if p.converted:
            np.matmul(d, p.factors, out=out)
            return
        for s in range(0, p.factors.shape[0], _CHUNK_PIXELS):
            chunk = p.factors[s : s + _CHUNK_PIXELS].astype(np.float32)
            out[:, s : s + _CHUNK_PIXELS] = d @ chunk.T

    def _read(self, views: IntArray, lights: IntArray, rows: slice, cols: slice) -> F32:
        h, w = rows.stop - rows.start, cols.stop - cols.start
        nl = self.shape[1]
        out = np.empty((len(views), len(lights), h, w, 3), np.float32)
        with open(self.header.path, "rb") as f:
            dirs = self._direction_factors(f)
            pixels = self._pixel_factors(f, rows, cols)
        # A few lights at a time: the temporaries of the colour model stay small (in cache);
        # all at once when the texel factors are converted chunk by chunk (once per view).
        step = max(1, _CHUNK_VALUES // (h * w))
        if not all(p.converted for p in pixels):
            step = len(lights)
        vals = np.empty((3, min(step, len(lights)), h * w), np.float32)
        with np.errstate(all="ignore"):
            for a, v in enumerate(views):
                dest = out[a].reshape(len(lights), h * w, 3)
                for s in range(0, len(lights), step):
                    part = lights[s : s + step]
                    chunk = vals[:, : len(part)]
                    for c in range(3):
                        self._product(dirs[c][v * nl + part], pixels[c], chunk[c])
                    cosine = None if self._cosine is None else self._cosine[part][:, None]
                    self._to_rgb(chunk, dest[s : s + step], cosine)
        if not np.all(np.isfinite(out)):
            raise self._fail(
                "data", "non-finite values after decoding (overflow in the colour model?)"
            )
        return out

    def _to_rgb(
        self, c: NDArray[np.float32], out: NDArray[np.float32], scale: NDArray[np.float32] | None
    ) -> None:
        """Channels (3, n, pixels) of the file's colour model to linear RGB in ``out``.

        ``out`` has shape (n, pixels, 3); ``scale`` (n, 1), the cosine, multiplies it.
        """
        model, eps = self.header.color_model, np.float32(LOG_EPS)
        planes: list[NDArray[np.float32]] = [c[0], c[1], c[2]]
        matrix, offset = None, None
        if model == 3:  # rgb = c @ M + mean
            matrix, offset = self.header.color_matrix.T, self.header.color_mean
        elif model == 4:
            matrix = _YCOCG_TO_RGB
        elif model == 12:
            planes = [np.exp(p) - eps for p in planes]
        elif model in (1, 9, 10, 11):
            matrix = _YUV_TO_RGB
            if model in (9, 10, 11):
                lum = np.exp(c[0])  # Y + eps
                planes[0] = lum - eps
                if model == 10:
                    planes[1:] = [np.sign(p) * np.exp(np.abs(p)) * eps for p in planes[1:]]
                elif model == 11:
                    planes[1:] = [p * lum for p in planes[1:]]
        for k in range(3):
            if matrix is None:
                value = planes[k]
            else:
                terms = [np.float32(m) * p for m, p in zip(matrix[k], planes, strict=True) if m]
                value = terms[0]
                for t in terms[1:]:
                    value += t
                if offset is not None:
                    value += np.float32(offset[k])
            out[..., k] = value if scale is None else value * scale


def open_ubo2014(path: str | os.PathLike[str]) -> BTF:
    """Open a UBO2014 ``.btf`` file as a lazily decoded BTF.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    BTF
        Data of shape (V, L, H, W, 3), linear RGB, row 0 at the top; views and lights as the
        file lists them (named ``ubo2014`` when they are that set).

    Examples
    --------
    >>> btf = open_ubo2014("carpet01_resampled_W400xH400_L151xV151.btf")  # doctest: +SKIP
    >>> btf.shape  # doctest: +SKIP
    (151, 151, 400, 400, 3)
    >>> img = btf.read(0, 0, slice(0, 64), slice(0, 64))  # a 64x64 corner only  # doctest: +SKIP
    """
    h = read_header(path)
    return BTF(
        Ubo2014Array(h),
        _direction_set(h.view_angles, h.path, "views"),
        _direction_set(h.light_angles, h.path, "lights"),
        name=source_name(h.path),
        provenance={
            "format": "ubo2014",
            "source": str(h.path),
            "signature": h.signature,
            "header_version": h.version,
            **h.meta,
            "cosine": "in the file" if h.cosine_in_data else "multiplied in on import",
            "rotations": h.rotations,
            "color_model": f"{h.color_model} ({COLOR_MODELS[h.color_model]})",
            "components": [ch.components for ch in h.channels],
            "scalar_bytes": [ch.scalar.itemsize for ch in h.channels],
            "layout": "U: pixels, S*V^T: directions" if h.pixels_in_u else "U: directions",
        },
        path=h.path,
    )
