"""The viewer's local web server: 127.0.0.1 only, a fixed set of folders, nothing else.

It serves the page (``/`` is ``index.html``), ``/app/...`` (the page's modules), ``/shaders/...``
(the GLSL files of btfquilt.render, from the package itself) and ``/package/...`` (the render
package built at start). A request is refused (404, the same answer for every refusal) unless it
names a plain file inside one of these folders with a known type: no directory listing, no
``..`` or dot segments (also percent-encoded), no symbolic links, no backslashes or NUL bytes.
``Host`` must name the loopback address (no DNS rebinding). Responses carry ``nosniff`` and a
content security policy of 'self'.
"""

from __future__ import annotations

import html
import shutil
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlsplit

from ..errors import BtfquiltError
from .site import SHADERS, STATIC

__all__ = ["CONTENT_TYPES", "LOOPBACK", "ViewerServer", "error_page"]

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
    roots: dict[str, Path]
    index: Path
    error: str | None
    host_names: set[str]


class _Handler(BaseHTTPRequestHandler):
    server: _Server
    server_version = "btfquilt-viewer"
    sys_version = ""

    def log_message(self, format: str, *args: Any) -> None:  # quiet
        pass

    def _send(self, status: int, body: bytes, ctype: str, head: bool) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        for k, v in SECURITY_HEADERS.items():
            self.send_header(k, v)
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
                for k, v in SECURITY_HEADERS.items():
                    self.send_header(k, v)
                self.end_headers()
                if not head:
                    shutil.copyfileobj(fh, self.wfile, 1 << 20)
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
    ) -> None:
        if host not in (LOOPBACK, "localhost"):
            raise BtfquiltError(f"serves the loopback address only, got {host!r}", field="host")
        if not 0 <= port <= 65535:
            raise BtfquiltError(f"expected 0 to 65535, got {port}", field="port")
        if package is None and error is None:
            raise BtfquiltError("expected a render package or an error to show", field="package")
        try:
            self.httpd = _Server((LOOPBACK, port), _Handler)
        except OSError as e:
            raise BtfquiltError(f"cannot listen on {LOOPBACK}:{port} ({e})", field="port") from e
        roots = {"app": STATIC / "app", "shaders": SHADERS}
        if package is not None:
            roots["package"] = Path(package)
        self.httpd.roots = roots
        self.httpd.index = STATIC / "index.html"
        self.httpd.error = error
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
