"""Atomic outputs: write under a temporary name in the target folder, then rename.

A failed or interrupted run (Ctrl-C, SIGTERM, SIGHUP) leaves no half-written output. An existing
output is only replaced when the caller says ``force``, and then only by one of its kind
(:class:`OutputKind`: a file by a file, a BTF store by a store, ...): never an unrelated
folder, a file where a folder is written, or a symbolic link. :func:`check_outputs` refuses an
output that is an input, lies inside one or holds one. Temporary names say which host and
process made them, so that a later run removes what a killed one left (:func:`remove_stale`).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import secrets
import shutil
import signal
import socket
import stat
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

from .errors import BtfquiltError

__all__ = [
    "BUNDLE",
    "FILE",
    "HOST_TAG",
    "OUTPUT_NAMES",
    "STOP_SIGNALS",
    "STORE",
    "VIEWER",
    "OutputKind",
    "Terminated",
    "atomic_dir",
    "atomic_file",
    "check_name",
    "check_output",
    "check_outputs",
    "deferred_interrupt",
    "interrupt_for",
    "interrupt_status",
    "kind_of",
    "open_regular",
    "process_alive",
    "remove_stale",
    "temporary_path",
]

PathLike = str | os.PathLike[str]

#: The signals that stop a command as Ctrl-C does (SIGHUP: its terminal went away).
STOP_SIGNALS: tuple[int, ...] = tuple(
    s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None
)


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised as a KeyboardInterrupt so that the cleanup of Ctrl-C runs."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def interrupt_for(signum: int) -> KeyboardInterrupt:
    """What stop signal ``signum`` raises: KeyboardInterrupt, or :class:`Terminated`."""
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


def interrupt_status(e: KeyboardInterrupt) -> int:
    """The exit status of a command stopped by ``e``: 128 + the signal (130 for Ctrl-C)."""
    return 128 + int(getattr(e, "signum", signal.SIGINT))


# -- kinds of output ---------------------------------------------------------------------------

_MAX_MARKER_BYTES = 16 * 2**20


@dataclass(frozen=True)
class OutputKind:
    """What an output is; ``--force`` replaces an existing path only when it is one.

    ``name`` reads in a message ("a btfquilt bundle"); ``folder`` says whether it is a folder;
    ``holds(path)`` whether an existing file or folder (as ``folder`` says) is one.
    """

    name: str
    folder: bool
    holds: Callable[[Path], bool]


def _json_at(file: Path, *keys: str) -> Any:
    """The value at ``keys`` in the JSON file, or None where it is not there or not JSON."""
    try:
        if file.is_symlink() or not file.is_file() or file.stat().st_size > _MAX_MARKER_BYTES:
            return None
        value: Any = json.loads(file.read_bytes())
    except (OSError, ValueError):
        return None
    for key in keys:
        if not isinstance(value, dict):
            return None
        value = value.get(key)
    return value


def _is_viewer(path: Path) -> bool:
    # Its render package names its format (btfquilt.viewer.package.PACKAGE_FORMAT).
    package = _json_at(path / "package" / "material.json", "format")
    return package == "btfquilt-render-package" and (path / "index.html").is_file()


#: A plain file (PNG, MP4, .qmap.npz, JSON, ...): replaced by any file, never over a folder.
FILE = OutputKind("a file", False, lambda p: True)
#: A BTF store: its zarr.json holds ``{"btfquilt": {"format": "btf"}}`` (see btfquilt.btf).
STORE = OutputKind(
    "a btfquilt BTF store",
    True,
    lambda p: _json_at(p / "zarr.json", "attributes", "btfquilt", "format") == "btf",
)
#: A material bundle: its manifest.json has the format of btfquilt.compress.bundle.FORMAT.
BUNDLE = OutputKind(
    "a btfquilt bundle",
    True,
    lambda p: _json_at(p / "manifest.json", "format") == "btfquilt-material",
)
#: The viewer as a static folder (``btfquilt export --html``): index.html and its package.
VIEWER = OutputKind("a btfquilt viewer export", True, _is_viewer)


#: Leading bytes of files a user may give in the wrong place, and what each is.
_MAGIC = (
    (b"\x89PNG\r\n\x1a\n", "a PNG image"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"\x93NUMPY", "a NumPy array (.npy)"),
    (b"!DFMF08FC", "a UBO2014 BTF file (.btf)"),
    (b"glTF", "a glTF mesh (.glb)"),
)


def kind_of(path: PathLike) -> str | None:
    """What the existing ``path`` is, as a message names it ("a material bundle (.btfc)"): one
    of btfquilt's inputs and outputs or a common file; None when it is none of those. For
    messages that say what was given where something else was expected."""
    p = Path(path)
    try:
        if p.is_dir():
            for kind, what in (
                (STORE, "a BTF store (.btf.zarr)"),
                (BUNDLE, "a material bundle (.btfc)"),
                (VIEWER, "a viewer export (export --html)"),
            ):
                if kind.holds(p):
                    return what
            return None
        if not p.is_file():
            return None
        with open(p, "rb") as f:
            head = f.read(16)
    except OSError:
        return None
    for magic, what in _MAGIC:
        if head.startswith(magic):
            return what
    if head[4:8] == b"ftyp":
        return "an MP4 video"
    if head.startswith(b"PK\x03\x04"):
        import zipfile

        try:
            with zipfile.ZipFile(p) as z:
                names = set(z.namelist()[:1000])
        except Exception:  # a damaged archive raises many types
            return "a zip archive"
        if {"indices.npy", "meta.npy"} <= names:
            return "a Quilting Map (.qmap.npz)"
        if names and all(n.endswith(".npy") for n in names):
            return "a NumPy archive (.npz)"
        return "a zip archive"
    return None


@contextlib.contextmanager
def open_regular(
    path: PathLike,
    *,
    refused: Callable[[int], BtfquiltError],
    unreadable: Callable[[OSError], BtfquiltError],
    follow_links: bool = True,
) -> Iterator[BinaryIO]:
    """``path`` opened for reading as untrusted input: without blocking on a FIFO (nor following
    a final symbolic link unless ``follow_links``), then checked on the open descriptor, so that
    ``refused(st_mode)`` is raised for anything but a regular file, even one swapped in since
    the caller looked; ``unreadable(error)`` is raised if it cannot be opened."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    if not follow_links:
        flags |= getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags)
    except OSError as e:
        raise unreadable(e) from None
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise refused(mode)
        os.set_blocking(fd, True)
        f = os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise
    with f:
        yield f


def _unlike(path: Path, kind: OutputKind) -> str | None:
    """Why the existing ``path`` must not be replaced by ``kind`` (None: it may)."""
    st = path.lstat()
    if stat.S_ISLNK(st.st_mode):
        return "is a symbolic link (it is not followed)"
    if stat.S_ISDIR(st.st_mode):
        if not kind.folder:
            return f"is a folder, not {kind.name}"
        return None if kind.holds(path) else f"is a folder that is not {kind.name}"
    if stat.S_ISREG(st.st_mode):
        if kind.folder:
            return f"is a file, not {kind.name}"
        return None if kind.holds(path) else f"is a file that is not {kind.name}"
    return "is neither a file nor a folder"


#: What the command line writes under a name the user gives: (what it is, the ending a name
#: should have, the endings accepted). A name that says otherwise (``-o k.jpg`` for a PNG) is
#: refused (:func:`check_name`).
OUTPUT_NAMES: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "png": ("a PNG image", ".png", (".png",)),
    "mp4": ("an MP4 video", ".mp4", (".mp4",)),
    "qmap": ("a Quilting Map", ".qmap.npz", (".npz",)),
    "store": ("a BTF store", ".btf.zarr", (".zarr",)),
    "bundle": ("a material bundle", ".btfc", (".btfc",)),
    "html": ("an HTML page", ".html", (".html", ".htm")),
}


def check_name(path: PathLike, what: str, option: str | None = None) -> Path:
    """Refuse an output name whose ending is not that of what is written there (``what``, a key
    of :data:`OUTPUT_NAMES`): the file would not open as its name says."""
    path = Path(path)
    noun, ending, accepted = OUTPUT_NAMES[what]
    name = path.name.lower()
    if not name.endswith(accepted) or name in accepted:
        raise BtfquiltError(
            f"{noun} is written here; expected a name ending in {ending}", path=path, field=option
        )
    return path


def check_output(path: PathLike, force: bool, kind: OutputKind) -> Path:
    """Refuse an existing output unless ``force``, and even then one that is not ``kind``.

    Returns the path. A symbolic link is never replaced (nor followed to replace its target).
    """
    path = Path(path)
    if os.path.lexists(path):
        if not force:
            raise BtfquiltError("already exists (use --force to overwrite)", path=path)
        why = _unlike(path, kind)
        if why is not None:
            raise BtfquiltError(f"{why}; refusing to replace it even with --force", path=path)
    if not path.parent.is_dir():
        raise BtfquiltError("the output folder does not exist", path=path.parent)
    return path


def _resolve(path: Path) -> Path:
    try:
        return path.resolve()
    except (OSError, RuntimeError):  # a loop of symbolic links
        return path.absolute()


def _places(path: Path) -> set[Path]:
    """Where ``path`` is: resolved through symbolic links, and the link itself where it is one."""
    return {_resolve(path), _resolve(path.parent) / path.name}


def check_outputs(
    inputs: Iterable[PathLike | None], outputs: Mapping[str, PathLike | None]
) -> None:
    """Refuse, before anything is written, an output that is an input, lies inside one or holds
    one, and two outputs that are one path.

    ``outputs`` maps each output's option (``-o``, ``--seams``) to its path. None (an option not
    given) and inputs that do not exist (a built-in mesh name) are skipped. Paths are compared
    resolved, through symbolic links.
    """
    ins = [(Path(p), _places(Path(p))) for p in inputs if p is not None and os.path.lexists(p)]
    seen: list[tuple[str, set[Path]]] = []
    for option, out in outputs.items():
        if out is None:
            continue
        out = Path(out)
        here = _places(out)
        for other, there in seen:
            if here & there:
                why = f"is also the path of {other}; two outputs cannot share one path"
                raise BtfquiltError(why, path=out, field=option)
        seen.append((option, here))
        for src, there in ins:
            if here & there or (out.exists() and os.path.samefile(out, src)):
                why = "the output would replace the source"
            elif any(t in h.parents for h in here for t in there):
                why = f"is inside the input {src}; refusing to write into the source"
            elif any(h in t.parents for h in here for t in there):
                why = f"holds the input {src}; replacing it would remove the source"
            else:
                continue
            raise BtfquiltError(why, path=out, field=option)


# -- interrupts --------------------------------------------------------------------------------


@contextlib.contextmanager
def deferred_interrupt() -> Iterator[None]:
    """Hold Ctrl-C, SIGTERM and SIGHUP back until the block is done, then deliver the first one
    caught to its handler as it would have been (KeyboardInterrupt, :class:`Terminated`, or the
    default action).

    For writes that other threads finish (Zarr's I/O loop): an interrupt in the middle would
    leave them writing into a folder that is being removed. Ignored signals stay ignored.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous: dict[int, Any] = {}
    for s in STOP_SIGNALS:
        if signal.getsignal(s) not in (signal.SIG_IGN, None):  # None: not set from Python
            previous[s] = signal.signal(s, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if caught:
            signal.raise_signal(caught[0])


# -- temporary names and what killed runs leave ----------------------------------------------

# The host in temporary names: a folder shared between machines (or containers, each with pids
# of its own) holds temporary names of live processes that this one cannot see.
HOST_TAG = hashlib.sha1(socket.gethostname().encode(), usedforsecurity=False).hexdigest()[:6]
_TEMPORARY = re.compile(
    r"\.(?P<name>.+)\.btfquilt-(?P<host>[0-9a-f]{6})-(?P<pid>[1-9][0-9]{0,9})-[0-9a-f]{8}"
    r"\.(?P<what>tmp|old)",
    re.DOTALL,
)


def temporary_path(path: PathLike) -> Path:
    """A new name beside ``path`` for writing it, that :func:`remove_stale` recognises:
    ``.NAME.btfquilt-HOST-PID-TOKEN.tmp`` (HOST: a hash of the host name, PID: this process)."""
    path = Path(path)
    token = secrets.token_hex(4)
    return path.with_name(f".{path.name}.btfquilt-{HOST_TAG}-{os.getpid()}-{token}.tmp")


def process_alive(pid: int) -> bool:
    if os.name == "nt":  # os.kill would end the process there: never remove
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (OSError, OverflowError):  # another user's process (EPERM), or unknown: keep
        return True
    return True


def remove_stale(folder: PathLike) -> list[Path]:
    """Remove what killed btfquilt runs left in ``folder``; return the paths acted on.

    Only names of exactly the pattern of :func:`temporary_path`, made on this host by a process
    that is no longer alive: ``.NAME.btfquilt-HOST-PID-TOKEN.tmp`` is an unfinished output and
    is removed; ``.NAME.btfquilt-HOST-PID-TOKEN.old`` is an output that was being replaced: it
    is removed where ``NAME`` exists (the new one got in place), else moved back to ``NAME``.
    Anything else is left alone, as are the names of live processes and of other hosts. Best
    effort: errors are ignored. Safe on any folder, e.g. before making a temporary folder named
    by :func:`temporary_path` in the system's temporary folder.
    """
    done: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return done
    for entry in entries:
        m = _TEMPORARY.fullmatch(entry.name)
        if m is None or m["host"] != HOST_TAG or process_alive(int(m["pid"])):
            continue
        path = Path(entry.path)
        try:
            original = path.with_name(m["name"])
            if m["what"] == "old" and not os.path.lexists(original):
                os.replace(path, original)
            else:
                _remove(path)
        except OSError:
            continue
        done.append(path)
    return done


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def _commit(tmp: Path, path: Path, force: bool, kind: OutputKind) -> None:
    """Move ``tmp`` to ``path``; what was there is removed only once the new one is in place."""
    with deferred_interrupt():
        if not os.path.lexists(path):
            os.replace(tmp, path)
            return
        check_output(path, force, kind)  # again: it may have appeared while the output was made
        trash = tmp.with_suffix(".old")  # of the same pattern: a kill -9 here is undone later
        os.replace(path, trash)
        try:
            os.replace(tmp, path)
        except BaseException:
            os.replace(trash, path)
            raise
        _remove(trash)


@contextlib.contextmanager
def _atomic(
    path: PathLike, force: bool, kind: OutputKind, make: Callable[[Path], None]
) -> Iterator[Path]:
    path = check_output(path, force, kind)
    remove_stale(path.parent)
    # The name is known before anything exists, so an interrupt at any point can clean up.
    tmp = temporary_path(path)
    try:
        make(tmp)
        yield tmp
        _commit(tmp, path, force, kind)
    except BaseException as e:
        with deferred_interrupt():  # a second Ctrl-C must not stop the cleanup halfway
            _remove(tmp)
        # A full disk, a read-only folder: one line naming the output, not the temporary name.
        if isinstance(e, OSError) and (
            e.filename is None or str(tmp) in str(e.filename) or str(path) in str(e.filename)
        ):
            raise BtfquiltError(f"cannot write it ({e.strerror or e})", path=path) from None
        raise


@contextlib.contextmanager
def atomic_dir(path: PathLike, force: bool = False, *, kind: OutputKind) -> Iterator[Path]:
    """Yield a temporary folder beside ``path``; it becomes ``path`` if the block succeeds.

    An existing ``path`` is replaced only with ``force`` and only when it is ``kind``.
    """
    if not kind.folder:
        raise ValueError(f"atomic_dir writes a folder, not {kind.name}")
    with _atomic(path, force, kind, lambda tmp: tmp.mkdir()) as tmp:
        yield tmp


@contextlib.contextmanager
def atomic_file(path: PathLike, force: bool = False, *, kind: OutputKind = FILE) -> Iterator[Path]:
    """Yield a temporary file name beside ``path``; it becomes ``path`` if the block succeeds.

    An existing ``path`` is replaced only with ``force`` and only when it is ``kind`` (a file).
    """
    if kind.folder:
        raise ValueError(f"atomic_file writes a file, not {kind.name}")
    with _atomic(path, force, kind, lambda tmp: tmp.touch(exist_ok=False)) as tmp:
        yield tmp
