"""The browser viewer's commands: ``view`` (a local server) and ``export`` (a static folder)."""

from __future__ import annotations

import argparse
from typing import Any

from ._args import add_any_sample, add_environment, bounded


def _add_environment(p: argparse.ArgumentParser) -> None:
    """The page's first environment (the panel changes it)."""
    add_environment(
        p,
        "the environment the page lights by first: studio (default), sky, white, none, or an "
        "equirectangular .hdr / .exr map (shipped with the page, offered beside the built-ins)",
    )


def _env_options(a: argparse.Namespace) -> dict[str, Any]:
    return {"env": a.env, "env_rotation": a.env_rotation, "env_intensity": a.env_intensity,
            "background": a.background}  # fmt: skip


def _add_dense(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--dense",
        metavar="STORE",
        help="the dense sample, NAME.btf.zarr, for the compressed/dense toggle (default: the "
        "bundle's recorded input, where it exists); built when the page first shows it",
    )


def add_view(sub: Any) -> None:
    p = sub.add_parser(
        "view", help="look at a material in the browser (WebGL2, a local server on 127.0.0.1)"
    )
    p.add_argument("bundle", help="a compressed material bundle, NAME.btfc")
    p.add_argument("--qmap", help="a Quilting Map, NAME.qmap.npz (default: the bundle's own)")
    p.add_argument("--mesh", default="plane", help="plane, sphere, torus-knot or a mesh file")
    p.add_argument(
        "--port", type=bounded(int, 0, 65535), default=0,
        help="port on 127.0.0.1 (default: a free one)",
    )  # fmt: skip
    p.add_argument("--no-browser", action="store_true", help="print the URL, open no browser")
    _add_environment(p)
    _add_dense(p)
    add_any_sample(p)
    p.set_defaults(run=_view)


def _view(a: argparse.Namespace) -> dict[str, Any]:
    from ..viewer.commands import run_view

    return run_view(
        a.bundle,
        qmap=a.qmap,
        mesh=a.mesh,
        port=a.port,
        open_browser=not a.no_browser,
        dense=a.dense,
        any_sample=a.any_sample,
        env_options=_env_options(a),
    )


def add_export(sub: Any) -> None:
    p = sub.add_parser(
        "export",
        help="write the browser viewer of a material as a static folder or one HTML file",
        description="Write the browser viewer of a material: --html DIR, a folder for a web "
        "server (a page opened from disk cannot load its files), or --single-file PAGE.html, "
        "one file that opens from disk (the --mesh only, no dense sample).",
    )
    p.add_argument("bundle", help="a compressed material bundle, NAME.btfc")
    out = p.add_mutually_exclusive_group(required=True)
    out.add_argument("--html", metavar="DIR", help="the output folder, for a web server")
    out.add_argument(
        "--single-file", metavar="PAGE.html", help="one self-contained HTML file, opens from disk"
    )
    p.add_argument("--qmap", help="a Quilting Map, NAME.qmap.npz (default: the bundle's own)")
    p.add_argument("--mesh", default="plane", help="plane, sphere, torus-knot or a mesh file")
    p.add_argument(
        "--dense",
        nargs="?",
        const=True,
        default=False,
        metavar="STORE",
        help="with --html: include the dense sample for the compressed/dense toggle (a large "
        "file): STORE, NAME.btf.zarr, or without it the bundle's recorded input",
    )
    _add_environment(p)
    add_any_sample(p)
    p.add_argument("--force", action="store_true", help="overwrite an existing output")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(run=_export)


def _export(a: argparse.Namespace) -> dict[str, Any]:
    from ..viewer.commands import run_export

    return run_export(
        a.bundle, html=a.html, single_file=a.single_file, qmap=a.qmap, mesh=a.mesh,
        force=a.force, dense=a.dense, any_sample=a.any_sample, env_options=_env_options(a),
    )  # fmt: skip
