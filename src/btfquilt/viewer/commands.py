"""The ``view`` and ``export`` subcommands (``btfquilt.cli`` parses, these run)."""

from __future__ import annotations

import os
import re
import shutil
import sys
import tempfile
import threading
import time
import webbrowser
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TextIO

from .._atomic import HOST_TAG, deferred_interrupt, process_alive
from ..errors import BtfquiltError
from ..render.material import RenderMaterial
from .export import export_html, export_single_file
from .package import DENSE_FILE, write_dense
from .server import ViewerServer
from .site import Inputs, load_inputs, write_package_of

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


class _ViewPackage:
    """``view``'s render package, written while the server already answers: a request for one
    of its files waits until it is written, and the dense sample's form is built on the first
    request for one of its files (the page's toggle), in that request's thread."""

    def __init__(self, folder: Path, inputs: Inputs) -> None:
        self.folder = folder
        self.inputs = inputs
        self._written = threading.Event()
        self._failed: str | None = None
        self._stopping = threading.Event()
        self._dense_lock = threading.Lock()  # one build; later requests wait for it
        self._dense_done = False
        self._dense_error: BtfquiltError | None = None
        self._writing = threading.Lock()  # held while files are written into the folder

    def write(self) -> None:
        """Write the package, the dense form only announced (in the calling thread)."""
        try:
            write_package_of(self.folder, self.inputs, defer_dense=True)
        except BaseException as e:
            self._failed = str(e) if isinstance(e, BtfquiltError) else "the viewer is stopping"
            raise
        finally:
            self._written.set()

    def prepare(self, name: str) -> None:
        """:class:`.server.ViewerServer`'s ``prepare``: wait for the package; build the dense
        form when ``name`` is one of its files."""
        while not self._written.wait(0.2):
            if self._stopping.is_set():
                raise BtfquiltError("the viewer is stopping")
        if self._failed is not None:
            raise BtfquiltError(self._failed)
        if self.inputs.dense is not None and (
            name == DENSE_FILE or (name.startswith("dense-") and name.endswith(".bin"))
        ):
            self._build_dense()

    def _build_dense(self) -> None:
        with self._dense_lock:
            if not self._dense_done:
                try:
                    assert self.inputs.dense is not None
                    dense = RenderMaterial.dense(self.inputs.dense, self.inputs.qmap)
                    with self._writing:
                        if self._stopping.is_set():
                            raise BtfquiltError("the viewer is stopping")
                        write_dense(self.folder, dense)
                except BtfquiltError as e:
                    self._dense_error = e
                except (OSError, MemoryError) as e:  # a full disk; the folder gone at a stop
                    why = getattr(e, "strerror", None) or str(e) or type(e).__name__
                    self._dense_error = BtfquiltError(f"cannot prepare the dense sample ({why})")
                finally:
                    self._dense_done = True
            if self._dense_error is not None:
                raise self._dense_error

    def stop(self) -> None:
        """Refuse further requests and wait for a write in progress: no file is written into
        the folder after this returns."""
        self._stopping.set()
        with self._writing:
            pass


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
    env_options: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Serve the material on 127.0.0.1 until Ctrl-C, SIGTERM or SIGHUP (each a
    KeyboardInterrupt within :func:`btfquilt._progress.ctrl_c_checked`), then remove the
    temporary folder (:func:`view_folder`) that holds its render package.

    The URL is printed once the inputs are checked and the server listens; the package is
    written after that (the page's requests wait for it), the dense sample's form only when
    the page asks for it (:class:`_ViewPackage`). The folders that killed runs left are
    removed first (:func:`remove_stale_views`).

    Raises
    ------
    BtfquiltError
        For a missing or invalid bundle, Quilting Map, mesh or dense sample, or a port that
        cannot be had (before anything is served).
    KeyboardInterrupt
        For an interrupt while the package is written (the folder is removed).
    """
    out = out or sys.stdout
    remove_stale_views()
    inputs = load_inputs(bundle, qmap, mesh, dense, any_sample=any_sample, **(env_options or {}))
    tmp = view_folder()
    try:
        package = _ViewPackage(tmp, inputs)
        server = ViewerServer(tmp, port=port, prepare=package.prepare).start()
        try:
            print(
                f"btfquilt view: {inputs.model.name} at {server.url} (Ctrl-C to stop)",
                file=out,
                flush=True,
            )
            if open_browser and has_browser():
                webbrowser.open(server.url)
            package.write()  # an interrupt here ends the command as one (exit 130, 143, 129)
            try:
                while True:  # short sleeps: a signal that another thread took is handled here
                    time.sleep(0.2)
            except KeyboardInterrupt:  # Ctrl-C, SIGTERM, SIGHUP: the way to stop it
                pass
        finally:
            package.stop()
            server.shutdown()
    finally:
        with deferred_interrupt():  # a second Ctrl-C must not stop the removal halfway
            shutil.rmtree(tmp, ignore_errors=True)
    return {"stopped": server.url}


def run_export(
    bundle: str,
    *,
    html: str | None = None,
    single_file: str | None = None,
    qmap: str | None = None,
    mesh: str | None = None,
    force: bool = False,
    dense: str | bool = False,
    any_sample: bool = False,
    env_options: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """:func:`.export.export_html` (``html``, a folder) or :func:`.export.export_single_file`
    (``single_file``, one HTML file)."""
    if (html is None) == (single_file is None):
        raise BtfquiltError("expected one of --html DIR and --single-file PAGE.html")
    if single_file is not None:
        if dense is not False:
            raise BtfquiltError(
                "a single file holds no dense sample (export --html DIR --dense does)",
                field="--dense",
            )
        return export_single_file(
            single_file, bundle, qmap=qmap, mesh=mesh, force=force, any_sample=any_sample,
            env_options=env_options,
        )  # fmt: skip
    assert html is not None
    return export_html(
        html, bundle, qmap=qmap, mesh=mesh, force=force, dense=dense, any_sample=any_sample,
        env_options=env_options,
    )  # fmt: skip
