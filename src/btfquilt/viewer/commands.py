"""The ``view`` and ``export`` subcommands (``btfquilt.cli`` parses, these run)."""

from __future__ import annotations

import os
import re
import shutil
import sys
import tempfile
import webbrowser
from pathlib import Path
from typing import Any, TextIO

from .._atomic import HOST_TAG, deferred_interrupt, process_alive
from .export import export_html
from .server import ViewerServer
from .site import load_inputs, write_package_of

__all__ = ["has_browser", "remove_stale_views", "run_export", "run_view", "view_folder"]

#: ``view``'s temporary folder: ``btfquilt-view-HOST-PID-XXXXXXXX`` in the system's temporary
#: folder (HOST: a hash of the host name, PID: the process serving it, XXXXXXXX: tempfile's).
_VIEW_FOLDER = re.compile(rf"btfquilt-view-{HOST_TAG}-(?P<pid>[1-9][0-9]{{0,9}})-[a-z0-9_]{{8}}")


def has_browser() -> bool:
    """Whether a graphical browser can be opened (never a console one on a headless machine)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def view_folder() -> Path:
    """A new temporary folder for ``view``'s render package, named for :func:`remove_stale_views`
    (private to this user, as :func:`tempfile.mkdtemp` makes it)."""
    return Path(tempfile.mkdtemp(prefix=f"btfquilt-view-{HOST_TAG}-{os.getpid()}-"))


def remove_stale_views(folder: str | os.PathLike[str] | None = None) -> list[Path]:
    """Remove the folders that killed ``view`` runs (kill -9) left in ``folder`` (the system's
    temporary folder by default); return them.

    Only folders named exactly as :func:`view_folder` names them, made on this host by a process
    that is no longer alive and owned by this user: never a file, a symbolic link or a folder of
    a live ``view``. Best effort: errors are ignored.
    """
    folder = tempfile.gettempdir() if folder is None else folder
    uid = os.getuid() if hasattr(os, "getuid") else None
    done: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return done
    for entry in entries:
        m = _VIEW_FOLDER.fullmatch(entry.name)
        if m is None or process_alive(int(m["pid"])):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
            if not entry.is_dir(follow_symlinks=False) or (uid is not None and st.st_uid != uid):
                continue
        except OSError:
            continue
        shutil.rmtree(entry.path, ignore_errors=True)
        done.append(Path(entry.path))
    return done


def run_view(
    bundle: str,
    *,
    qmap: str | None = None,
    mesh: str | None = None,
    port: int = 0,
    open_browser: bool = True,
    out: TextIO | None = None,
    dense: str | None = None,
    any_sample: bool = False,
) -> dict[str, Any]:
    """Build the render package in a temporary folder (:func:`view_folder`), serve it on
    127.0.0.1 until Ctrl-C, SIGTERM or SIGHUP (each a KeyboardInterrupt within
    :func:`btfquilt._progress.ctrl_c_checked`), then remove the folder. The folders that killed
    runs left are removed first (:func:`remove_stale_views`).

    Raises
    ------
    BtfquiltError
        For a missing or invalid bundle, Quilting Map, mesh or dense sample, or a port that
        cannot be had (before anything is served).
    KeyboardInterrupt
        For an interrupt while the package is built (the folder is removed).
    """
    out = out or sys.stdout
    remove_stale_views()
    inputs = load_inputs(bundle, qmap, mesh, dense, any_sample=any_sample)
    tmp = view_folder()
    try:
        write_package_of(tmp, inputs)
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
        except KeyboardInterrupt:  # Ctrl-C, SIGTERM, SIGHUP: the way to stop it
            pass
        finally:
            server.shutdown()
    finally:
        with deferred_interrupt():  # a second Ctrl-C must not stop the removal halfway
            shutil.rmtree(tmp, ignore_errors=True)
    return {"stopped": server.url}


def run_export(
    out: str,
    bundle: str,
    *,
    qmap: str | None = None,
    mesh: str | None = None,
    force: bool = False,
    dense: str | None = None,
    any_sample: bool = False,
) -> dict[str, Any]:
    """:func:`.export.export_html`."""
    return export_html(
        out, bundle, qmap=qmap, mesh=mesh, force=force, dense=dense, any_sample=any_sample
    )
