"""``btfquilt export --single-file``: the viewer as one HTML file that opens from disk (file://).

Browsers do not let a page opened from disk load ES modules or ``fetch`` its files, so the page
carries them: the files of the static export (the page's modules, the shaders, the render
package without the dense sample, one mesh) in one deflated archive, base64 in a
``<script type="application/octet-stream">`` element, and a classic script
(``static/single-file.js``) that inflates it (``DecompressionStream``), answers the modules'
``fetch`` of a relative URL from it and loads the modules from ``blob:`` URLs, their relative
imports rewritten. The modules run unchanged.

The environment maps are in the archive; the texel-PCA form's light functions for the
environment table (``env-light-functions.bin``) are not derived yet, so that form's page has no
environment lighting (``export --html`` has it).

The render package's largest textures are derived data: the light table of the texel-PCA form
(the components times the light basis on a grid) and the mip level of the map (box-filtered
texels through the Quilting Map). The archive holds what they are made of instead (the
components, the view factor, the texels and the map, all in the package or the bundle) and a
*recipe* per texture, which the page follows as :mod:`btfquilt.render.material` does (the same
float32 arithmetic; a value on a rounding tie may come out one unit of the last place apart).
So the file stays near the bundle's size: base64 costs 4/3 of the deflated archive.

Archive: a little-endian uint32 n, n bytes of JSON ``{"files": {path: [offset, length]},
"recipes": {path: recipe}}``, then the files' bytes (offsets from there, multiples of 8).
"""

from __future__ import annotations

import base64
import json
import re
import tempfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import OutputKind
from ..errors import BtfquiltError
from ..render.material import RenderMaterial
from .package import write_package
from .site import SHADERS, STATIC, Inputs, render_materials

__all__ = ["GENERATOR", "PAGE", "is_single_file_page", "single_file_page"]

#: The mark of a page this writes (what ``--force`` replaces).
GENERATOR = '<meta name="generator" content="btfquilt export --single-file">'
_BOOT = STATIC / "single-file.js"
_MARK_BYTES = 4096
#: The page reads its archive as one string: a browser's longest is 2^29 - 24 characters (V8).
MAX_ARCHIVE_BASE64 = 2**29 - 2**20


def is_single_file_page(path: Path) -> bool:
    """Whether the file ``path`` is a page that :func:`single_file_page` wrote."""
    try:
        with open(path, "rb") as f:
            head = f.read(_MARK_BYTES)
    except OSError:
        return False
    return GENERATOR.encode() in head


#: A single-file viewer page (``btfquilt export --single-file``).
PAGE = OutputKind("a btfquilt single-file page", False, is_single_file_page)


def _floats(a: Any) -> list[float]:
    return [float(x) for x in np.asarray(a, np.float32).reshape(-1)]


def _light_table_recipe(mat: RenderMaterial, derive: dict[str, bytes]) -> dict[str, Any]:
    """How the page makes ``u_light_table`` of the texel-PCA form (``RenderMaterial._pca``)."""
    model = mat.model
    assert model is not None and model.components is not None and model.mean is not None
    m = model.components.shape[0]
    j, k = model.n_view_weights, model.basis.count
    vectors = np.concatenate([model.components, model.mean[None]]).astype("<f4")
    derive["derive/light-basis.bin"] = vectors.tobytes()  # (m + 1, j, k, 3)
    recipe: dict[str, Any] = {
        "derive": "light-table",
        "vectors": "derive/light-basis.bin",
        "components": m + 1,
        "view_weights": j,
        "basis": {"count": k, "order": model.basis.order, "hsh": model.basis.kind == "hsh"},
        "views": len(model.views),
        "res": mat.defines["LIGHT_TABLE_RES"],
        "groups": mat.defines["TEXEL_LAYERS"],
        "offset": _floats(mat.uniforms["u_lt_offset"]),
        "scale": _floats(mat.uniforms["u_lt_scale"]),
        "view_factor": None,
    }
    if model.view_factor is not None:
        derive["derive/view-factor.bin"] = np.asarray(model.view_factor, "<f4").tobytes()
        recipe["view_factor"] = "derive/view-factor.bin"
    return recipe


def _mips_recipe(mat: RenderMaterial, texels: str, qmap: str) -> dict[str, Any]:
    """How the page makes the first mip level ``u_mips`` of ``mat`` (``_mip_chain``) from the
    package's files ``texels`` (u_texels) and ``qmap`` (u_qmap of the same map)."""
    t = mat.textures["u_texels"]
    recipe: dict[str, Any] = {
        "derive": "mips",
        "texels": texels,
        "texel_format": t.format,
        "qmap": qmap,
        "sample": list(mat.qmap.sample_shape),
        "map": list(mat.qmap.size),
        "first": int(mat.uniforms["u_mip_first"]),
        "shape": [int(s) for s in mat.textures["u_mips"].levels[0].shape],
        "offset": None,
        "scale": None,
    }
    if mat.pca:  # offset + scale * the stored value (bytes: value / 255)
        recipe["offset"] = _floats(mat.uniforms["u_offset"])
        recipe["scale"] = _floats(mat.uniforms["u_scale"])
    return recipe


def _archive(files: dict[str, bytes], recipes: dict[str, Any]) -> bytes:
    """The files and recipes as one archive; every file starts at a multiple of 8 bytes (the
    page reads them as typed arrays in place)."""
    index: dict[str, Any] = {"files": {}, "recipes": recipes}
    parts, offset = [], 0
    for name, data in files.items():
        index["files"][name] = [offset, len(data)]
        pad = -len(data) % 8
        parts += [data, bytes(pad)]
        offset += len(data) + pad
    head = json.dumps(index, separators=(",", ":")).encode()
    head += b" " * (-(4 + len(head)) % 8)
    return len(head).to_bytes(4, "little") + head + b"".join(parts)


_STYLESHEET = re.compile(r'<link rel="stylesheet" href="(app/[\w.-]+\.css)">\n?')
_DROPPED = re.compile(
    r'<link rel="modulepreload"[^>]*>\n?|<script\b[^>]*\bsrc="[^"]*"[^>]*></script>\n?'
)


def _page(index: str, archive: bytes) -> bytes:
    """index.html with its style sheets inlined, its scripts replaced by the archive and the
    single-file start."""

    def style(m: re.Match[str]) -> str:
        return f"<style>\n{(STATIC / m.group(1)).read_text()}</style>\n"

    text = _STYLESHEET.sub(style, index)
    text = _DROPPED.sub("", text)
    text = text.replace('<meta charset="utf-8">', f'<meta charset="utf-8">\n{GENERATOR}', 1)
    data = base64.b64encode(archive).decode("ascii")
    if len(data) > MAX_ARCHIVE_BASE64:
        raise BtfquiltError(
            f"the page would carry {len(data) / 2**20:.0f} MiB of data, more than a browser "
            f"reads as one string ({MAX_ARCHIVE_BASE64 / 2**20:.0f} MiB); export --html DIR "
            "instead",
            field="--single-file",
        )
    boot = _BOOT.read_text()
    tail = (
        f'<script type="application/octet-stream" id="btfquilt-archive">{data}</script>\n'
        f"<script>\n{boot}</script>\n</body>"
    )
    head, sep, rest = text.rpartition("</body>")
    if not sep or GENERATOR not in head:
        raise RuntimeError("static/index.html: expected <meta charset> and </body>")
    return (head + tail + rest).encode()


def single_file_page(inputs: Inputs) -> tuple[bytes, dict[str, Any]]:
    """The page of ``inputs`` (its first mesh only, no dense sample) and a summary: the
    archive's files and bytes, the derived textures."""
    mat, raw = render_materials(inputs)
    meshes = {inputs.initial_mesh: inputs.meshes[inputs.initial_mesh]}
    files: dict[str, bytes] = {}
    recipes: dict[str, Any] = {}
    derive: dict[str, bytes] = {}
    with tempfile.TemporaryDirectory(prefix="btfquilt-single-file-") as tmp:
        package = Path(tmp)
        # The texel-PCA form's light functions (G_v) would outweigh the bundle here: until the
        # page derives them, such a page has no environment lighting.
        maps, labels = inputs.environments() if not mat.pca else ({}, {})
        doc = write_package(
            package, mat, meshes, raw=raw, initial_mesh=inputs.initial_mesh, info=inputs.info,
            environments=maps, environment_labels=labels, initial_environment=inputs.environment,
        )  # fmt: skip
        main = doc["textures"]
        if mat.pca:
            recipes[f"package/{main['u_light_table']['file']}"] = _light_table_recipe(mat, derive)
        recipes[f"package/{main['u_mips']['file']}"] = _mips_recipe(
            mat, f"package/{main['u_texels']['file']}", f"package/{main['u_qmap']['file']}"
        )
        if raw is not None:
            rt = {**main, **doc["variants"]["raw"]["textures"]}
            recipes[f"package/{rt['u_mips']['file']}"] = _mips_recipe(
                raw, f"package/{rt['u_texels']['file']}", f"package/{rt['u_qmap']['file']}"
            )
        for p in sorted(package.rglob("*")):
            name = f"package/{p.relative_to(package).as_posix()}"
            if p.is_file() and name not in recipes:
                files[name] = p.read_bytes()
    files.update(derive)
    for p in sorted(SHADERS.iterdir()):
        if p.is_file() and not p.name.startswith((".", "__")) and p.suffix != ".py":
            files[f"shaders/{p.name}"] = p.read_bytes()
    for p in sorted((STATIC / "app").glob("*.js")):
        files[f"app/{p.name}"] = p.read_bytes()
    archive = zlib.compress(_archive(files, recipes), 9)
    page = _page((STATIC / "index.html").read_text(), archive)
    return page, {
        "files": len(files) + len(recipes),
        "derived": sorted(recipes),
        "archive_bytes": len(archive),
    }
