"""The ``view`` and ``export`` subcommands (``btfquilt.cli`` parses, these run)."""

from __future__ import annotations

import os
import sys
import tempfile
import webbrowser
from pathlib import Path
from typing import Any, TextIO

from .export import export_html
from .server import ViewerServer
from .site import load_inputs, write_package_of

__all__ = ["has_browser", "run_export", "run_view"]


def has_browser() -> bool:
    """Whether a graphical browser can be opened (never a console one on a headless machine)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def run_view(
    bundle: str,
    *,
    qmap: str | None = None,
    mesh: str | None = None,
    port: int = 0,
    open_browser: bool = True,
    out: TextIO | None = None,
    dense: str | None = None,
) -> dict[str, Any]:
    """Build the render package in a temporary folder, serve it on 127.0.0.1 until Ctrl-C.

    Raises
    ------
    BtfquiltError
        For a missing or invalid bundle, Quilting Map, mesh or dense sample, or a port that
        cannot be had (before anything is served).
    """
    out = out or sys.stdout
    inputs = load_inputs(bundle, qmap, mesh, dense)
    with tempfile.TemporaryDirectory(prefix="btfquilt-view-") as tmp:
        write_package_of(Path(tmp), inputs)
        server = ViewerServer(tmp, port=port)
        try:
            print(
                f"btfquilt view: {inputs.model.name} at {server.url} (Ctrl-C to stop)",
                file=out,
                flush=True,
            )
            if open_browser and has_browser():
                webbrowser.open(server.url)
            server.serve_forever()
        except KeyboardInterrupt:
            pass
        finally:
            server.shutdown()
    return {"stopped": server.url}


def run_export(
    out: str,
    bundle: str,
    *,
    qmap: str | None = None,
    mesh: str | None = None,
    force: bool = False,
    dense: str | None = None,
) -> dict[str, Any]:
    """:func:`.export.export_html`."""
    return export_html(out, bundle, qmap=qmap, mesh=mesh, force=force, dense=dense)
