"""The viewer's local web server: 127.0.0.1 only, a fixed set of folders, nothing else.

It serves the page (``/`` is ``index.html``), ``/app/...`` (the page's modules), ``/shaders/...``
(the GLSL files of btfquilt.render, from the package itself) and ``/package/...`` (the render
package; a request for one of its files first waits for ``prepare``, which may build it). A request
is refused (404, the same answer for every refusal) unless it names a plain file inside one of
these folders with a known type: no directory listing, no ``..`` or dot segments (also
percent-encoded), no symbolic links, no backslashes or NUL bytes. ``Host`` must name the loopback
address (no DNS rebinding). Every response, errors included, carries ``nosniff``, a content
security policy of 'self' and the rest of :data:`SECURITY_HEADERS`.

Hostile clients are bounded: at most ``max_threads`` connections are handled at once (the rest
wait in a listen backlog of 256); a request's line and headers must arrive within ``timeout``
seconds of the connection (a stalled or dripped request is closed unanswered); an answer whose
client stops reading for ``timeout`` seconds is dropped; HTTP/0.9 (no version, no headers) is
refused.
"""

from __future__ import annotations

import html
import io
import shutil
import socket
import sys
import threading
import time
from collections.abc import Callable
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlsplit

from ..errors import BtfquiltError
from .site import SHADERS, STATIC

__all__ = ["CONTENT_TYPES", "LOOPBACK", "SECURITY_HEADERS", "ViewerServer", "error_page"]

LOOPBACK = "127.0.0.1"
CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".json": "application/json",
    ".bin": "application/octet-stream",
    ".glsl": "text/plain; charset=utf-8",
    ".vert": "text/plain; charset=utf-8",
    ".frag": "text/plain; charset=utf-8",
    ".png": "image/png",
}
SECURITY_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cross-Origin-Resource-Policy": "same-origin",
    "X-Frame-Options": "DENY",
    "Content-Security-Policy": "default-src 'self'; img-src 'self' data: blob:; "
    "object-src 'none'; base-uri 'none'; frame-ancestors 'none'; form-action 'none'",
    "Cache-Control": "no-store",
}


def error_page(title: str, message: str) -> bytes:
    """A small HTML page saying what is wrong."""
    return (
        '<!doctype html>\n<html lang="en"><head><meta charset="utf-8">'
        f'<title>btfquilt viewer: {html.escape(title)}</title><link rel="icon" href="data:,">'
        '</head>\n<body style="font-family: sans-serif; margin: 2em; max-width: 50em">'
        f"<h1>btfquilt viewer: {html.escape(title)}</h1>\n"
        f'<p id="error">{html.escape(message)}</p>\n</body></html>\n'
    ).encode()


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    request_queue_size = 256  # a burst of connections waits to be accepted instead of failing
    roots: dict[str, Path]
    index: Path
    error: str | None
    host_names: set[str]
    prepare: Callable[[str], None] | None

    def __init__(self, address: tuple[str, int], timeout: float, max_threads: int) -> None:
        self.idle_timeout = timeout
        self.slots = threading.Semaphore(max_threads)
        self.stopping = False
        super().__init__(address, _Handler)

    def process_request(self, request: Any, client_address: Any) -> None:
        # No free handler: stop accepting, so that further connections wait in the backlog.
        while not self.slots.acquire(timeout=0.2):
            if self.stopping:
                self.shutdown_request(request)
                return
        try:
            super().process_request(request, client_address)
        except Exception:  # no thread started (none to be had); on Ctrl-C the server stops
            self.slots.release()
            raise

    def process_request_thread(self, request: Any, client_address: Any) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            self.slots.release()

    def handle_error(self, request: Any, client_address: Any) -> None:
        if isinstance(sys.exc_info()[1], OSError):  # a client gone or reset: no traceback
            return
        super().handle_error(request, client_address)

    def shutdown(self) -> None:
        self.stopping = True
        super().shutdown()


class _Reader(io.RawIOBase):
    """A connection's reads, each given only what is left of the time for the request: a
    stalled request, or one dripped a byte at a time, ends in TimeoutError."""

    def __init__(self, sock: socket.socket, timeout: float) -> None:
        super().__init__()
        self.sock = sock
        self.timeout = timeout
        self.deadline = time.monotonic() + timeout

    def readable(self) -> bool:
        return True

    def readinto(self, b: Any) -> int:
        left = self.deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError("the request was not read in time")
        self.sock.settimeout(left)
        try:
            return self.sock.recv_into(b)
        finally:
            self.sock.settimeout(self.timeout)  # for writes: the idle time-out


class _Handler(BaseHTTPRequestHandler):
    server: _Server
    raw_requestline: bytes
    server_version = "btfquilt-viewer"
    sys_version = ""
    # A request line with no valid version is answered with a status line and headers (the
    # stdlib's default, HTTP/0.9, sends a bare body); HTTP/0.9 itself is refused.
    default_request_version = "HTTP/1.0"

    def setup(self) -> None:
        super().setup()
        self.connection.settimeout(self.server.idle_timeout)
        self.rfile.close()  # the socket stays open; it is read through _Reader instead
        self._reader = _Reader(self.connection, self.server.idle_timeout)
        self.rfile = io.BufferedReader(self._reader)

    def handle_one_request(self) -> None:
        # Each request (a kept-alive connection's next one too) has the time-out from now.
        self._reader.deadline = time.monotonic() + self.server.idle_timeout
        super().handle_one_request()

    def parse_request(self) -> bool:
        words = str(self.raw_requestline, "iso-8859-1").rstrip("\r\n").split()
        if len(words) == 2:  # HTTP/0.9: no Host to check, and an answer with no headers
            self.close_connection = True
            self.command, self.request_version = "", self.default_request_version
            self.requestline = " ".join(words)
            self._refuse(HTTPStatus.HTTP_VERSION_NOT_SUPPORTED, False, "HTTP/0.9 is not served")
            return False
        return super().parse_request()

    def send_response(self, code: int, message: str | None = None) -> None:
        # The status's own phrase (the stdlib puts request text in some errors' reason), and
        # the security headers on every answer, errors included.
        super().send_response(code)
        for k, v in SECURITY_HEADERS.items():
            self.send_header(k, v)

    def send_error(self, code: int, message: str | None = None, explain: str | None = None) -> None:
        """The stdlib's refusals (400 bad syntax, 414, 431, 501, 505) as this server's error
        page, which repeats nothing of the request (the stdlib's messages quote it)."""
        self.close_connection = True
        # Some come before the method is known (505, 414): a HEAD is told by its request line.
        line = getattr(self, "raw_requestline", b"")
        self._refuse(code, self.command == "HEAD" or line.split(b" ", 1)[0] == b"HEAD")

    def log_message(self, format: str, *args: Any) -> None:  # quiet
        pass

    def _send(self, status: int, body: bytes, ctype: str, head: bool) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        if not head:
            self.wfile.write(body)

    def _refuse(self, status: int, head: bool, message: str = "") -> None:
        title = f"{status} {HTTPStatus(status).phrase}"
        self._send(status, error_page(title, message or title), CONTENT_TYPES[".html"], head)

    def _resolve(self, path: str) -> Path | None:
        """The file that URL path ``path`` names, or None for anything refused."""
        if path in ("/", "/index.html"):
            return self.server.index
        if not path.startswith("/") or "\\" in path or "\x00" in path:
            return None
        parts = path[1:].split("/")
        if len(parts) < 2 or any(p in ("", ".", "..") or p.startswith(".") for p in parts):
            return None
        root = self.server.roots.get(parts[0])
        if root is None:
            return None
        f = root
        for p in parts[1:]:
            f = f / p
            if f.is_symlink():
                return None
        try:
            f.resolve(strict=True).relative_to(root.resolve(strict=True))
        except (OSError, ValueError):
            return None
        if not f.is_file() or f.suffix not in CONTENT_TYPES:
            return None
        return f

    def _serve(self, head: bool) -> None:
        host = (self.headers.get("Host") or "").strip().lower()
        if host not in self.server.host_names:
            self._refuse(HTTPStatus.FORBIDDEN, head, "expected a request to the loopback address")
            return
        try:
            path = unquote(urlsplit(self.path).path, errors="strict")
        except (UnicodeDecodeError, ValueError):
            self._refuse(HTTPStatus.BAD_REQUEST, head)
            return
        if self.server.error is not None and path in ("/", "/index.html"):
            body = error_page("cannot show the material", self.server.error)
            self._send(HTTPStatus.INTERNAL_SERVER_ERROR, body, CONTENT_TYPES[".html"], head)
            return
        prepare = self.server.prepare
        if prepare is not None and path.startswith("/package/"):
            try:
                prepare(path.removeprefix("/package/"))
            except BtfquiltError as e:
                body = error_page("cannot show the material", str(e))
                self._send(HTTPStatus.INTERNAL_SERVER_ERROR, body, CONTENT_TYPES[".html"], head)
                return
        f = self._resolve(path)
        if f is None:
            self._refuse(HTTPStatus.NOT_FOUND, head)
            return
        try:
            size = f.stat().st_size
            with open(f, "rb") as fh:
                self.send_response(HTTPStatus.OK)
                self.send_header("Content-Type", CONTENT_TYPES[f.suffix])
                self.send_header("Content-Length", str(size))
                self.end_headers()
                if not head:  # chunks small enough to be sent within the idle time-out
                    shutil.copyfileobj(fh, self.wfile, 1 << 18)
        except (BrokenPipeError, ConnectionResetError):
            pass

    def do_GET(self) -> None:
        self._serve(False)

    def do_HEAD(self) -> None:
        self._serve(True)


class ViewerServer:
    """An HTTP server for the viewer's page on 127.0.0.1.

    Parameters
    ----------
    package : path, optional
        The render package folder served as ``/package/`` (see :func:`.site.write_package_of`).
    port : int
        0 (default) for a free port.
    error : str, optional
        Serve a page saying this instead of the viewer (``/`` answers 500 with the message).
    host : str
        Only the loopback address is accepted.
    timeout : float
        Seconds a request's line and headers may take to arrive (a stalled or dripped one is
        closed unanswered), and that a client may stop reading an answer.
    max_threads : int
        Connections handled at once; more wait in the listen backlog.
    prepare : callable, optional
        Called with the path inside the package (``dense.json``) before a file of it is
        served, from the request's thread: it may wait for the file or build it; a
        BtfquiltError it raises is answered 500 with its message.

    Raises
    ------
    BtfquiltError
        For another host, or a port that cannot be had.
    """

    def __init__(
        self,
        package: str | Path | None = None,
        *,
        port: int = 0,
        error: str | None = None,
        host: str = LOOPBACK,
        timeout: float = 5.0,
        max_threads: int = 32,
        prepare: Callable[[str], None] | None = None,
    ) -> None:
        if host not in (LOOPBACK, "localhost"):
            raise BtfquiltError(f"serves the loopback address only, got {host!r}", field="host")
        if not 0 <= port <= 65535:
            raise BtfquiltError(f"expected 0 to 65535, got {port}", field="port")
        if package is None and error is None:
            raise BtfquiltError("expected a render package or an error to show", field="package")
        if not 0 < timeout <= 3600:
            raise BtfquiltError(f"expected 0 to 3600 seconds, got {timeout}", field="timeout")
        if not 1 <= max_threads <= 1024:
            raise BtfquiltError(f"expected 1 to 1024, got {max_threads}", field="max_threads")
        try:
            self.httpd = _Server((LOOPBACK, port), timeout, max_threads)
        except OSError as e:
            raise BtfquiltError(f"cannot listen on {LOOPBACK}:{port} ({e})", field="port") from e
        roots = {"app": STATIC / "app", "shaders": SHADERS}
        if package is not None:
            roots["package"] = Path(package)
        self.httpd.roots = roots
        self.httpd.index = STATIC / "index.html"
        self.httpd.error = error
        self.httpd.prepare = prepare
        self.port = int(self.httpd.server_address[1])
        self.httpd.host_names = {f"{LOOPBACK}:{self.port}", f"localhost:{self.port}"}
        self._thread: threading.Thread | None = None

    @property
    def address(self) -> tuple[str, int]:
        return (str(self.httpd.server_address[0]), self.port)

    @property
    def url(self) -> str:
        return f"http://{LOOPBACK}:{self.port}/"

    def serve_forever(self) -> None:
        """Serve until :meth:`shutdown` (from another thread) or Ctrl-C (KeyboardInterrupt)."""
        self.httpd.serve_forever(poll_interval=0.2)

    def start(self) -> ViewerServer:
        """Serve from a background thread."""
        self._thread = threading.Thread(target=self.serve_forever, daemon=True)
        self._thread.start()
        return self

    def shutdown(self) -> None:
        """Stop serving and release the socket."""
        if self._thread is not None:
            self.httpd.shutdown()
            self._thread.join()
            self._thread = None
        self.httpd.server_close()

    def __enter__(self) -> ViewerServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()
