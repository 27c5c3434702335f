"""The shader files and their host side: ``#include`` resolution and the ``#version`` prelude.

The ``.glsl`` files under ``shaders/`` carry no ``#version`` line (DESIGN.md): each host prepends
its own, desktop GL ``#version 330 core`` here, ``#version 300 es`` in the browser, followed by the
material's ``#define`` lines. ``#include "name"`` pulls a file in once (later includes of the same
file are dropped), so the library files can include what they need.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from importlib import resources

from ..errors import BtfquiltError

__all__ = ["DESKTOP", "WEBGL2", "shader_names", "shader_source"]

DESKTOP = "#version 330 core\n"
WEBGL2 = (
    "#version 300 es\nprecision highp float;\nprecision highp int;\n"
    "precision highp sampler2DArray;\nprecision highp usampler2D;\n"
)

_INCLUDE = re.compile(r'^\s*#include\s+"([\w.-]+)"\s*$', re.MULTILINE)


def shader_names() -> list[str]:
    """The shader library's file names."""
    return sorted(p.name for p in resources.files(__package__).joinpath("shaders").iterdir())


def _read(name: str) -> str:
    path = resources.files(__package__).joinpath("shaders", name)
    if not path.is_file():
        raise BtfquiltError(f"no shader file {name!r}", path=str(path), field="#include")
    return path.read_text(encoding="utf-8")


def _resolve(name: str, seen: set[str]) -> str:
    if name in seen:
        return ""
    seen.add(name)
    return _INCLUDE.sub(lambda m: _resolve(m.group(1), seen), _read(name))


def shader_source(
    name: str,
    defines: Mapping[str, int | float] | None = None,
    prelude: str = DESKTOP,
    text: str | None = None,
) -> str:
    """The complete source of shader ``name`` (or of ``text``, whose includes name library
    files): prelude, ``#define`` lines, resolved includes."""
    lines = "".join(f"#define {k} {v}\n" for k, v in (defines or {}).items())
    seen: set[str] = set()
    body = (
        _resolve(name, seen)
        if text is None
        else _INCLUDE.sub(lambda m: _resolve(m.group(1), seen), text)
    )
    return prelude + lines + body
