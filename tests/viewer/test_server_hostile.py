"""The viewer's server on hostile input: a flood of connections, stalled or dripped requests,
HTTP/0.9, malformed requests (every answer carries the security headers and quotes nothing of
the request); `view`'s temporary folder on Ctrl-C, SIGTERM, SIGHUP and after a kill -9
(issue 17)."""

from __future__ import annotations

import os
import re
import select
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from interrupt import dead_pid

from btfquilt._atomic import HOST_TAG, Terminated
from btfquilt.cli import main
from btfquilt.viewer.server import SECURITY_HEADERS, ViewerServer


@pytest.fixture
def folder(tmp_path) -> Path:
    """A served folder of one small file (no material needed)."""
    (tmp_path / "a.json").write_text('{"a": 1}')
    return tmp_path


def exchange(port: int, data: bytes, timeout: float = 10) -> bytes:
    """All the server sends back to ``data`` until it closes the connection."""
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as s:
        s.sendall(data)
        chunks = []
        while chunk := s.recv(1 << 16):
            chunks.append(chunk)
    return b"".join(chunks)


def parse(answer: bytes) -> tuple[int, dict[str, str], bytes]:
    head, _, body = answer.partition(b"\r\n\r\n")
    lines = head.decode("iso-8859-1").split("\r\n")
    m = re.fullmatch(r"HTTP/1\.[01] (\d{3}) .*", lines[0])
    assert m, answer[:200]
    headers = dict(line.split(": ", 1) for line in lines[1:])
    return int(m.group(1)), {k.lower(): v for k, v in headers.items()}, body


def request(port: int, path: str = "/package/a.json", timeout: float = 10) -> int | str:
    """The status of a GET, or the name of the error that stopped it."""
    data = f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: close\r\n\r\n"
    try:
        return parse(exchange(port, data.encode(), timeout))[0]
    except (OSError, AssertionError) as e:
        return type(e).__name__


def test_200_concurrent_requests_are_all_answered(folder):
    n = 200
    with ViewerServer(folder).start() as server:
        start = threading.Barrier(n)

        def one(_: int) -> int | str:
            start.wait(timeout=30)
            return request(server.port)

        t0 = time.monotonic()
        with ThreadPoolExecutor(n) as pool:
            got = list(pool.map(one, range(n)))
        elapsed = time.monotonic() - t0
    failed = [g for g in got if g != 200]
    assert not failed, (f"{len(failed)} of {n} failed", sorted(set(map(str, failed))))
    assert elapsed < 30


def live_threads() -> int:
    return threading.active_count()


def test_stalled_requests_are_closed_and_threads_are_bounded(folder):
    with ViewerServer(folder, timeout=0.5, max_threads=4).start() as server:
        base = live_threads()
        port = server.port
        host = f"Host: 127.0.0.1:{port}\r\n".encode()
        partial = [b"", b"GET /package/a.js", b"GET /package/a.json HTTP/1.1\r\n" + host]
        socks = []
        try:
            t0 = time.monotonic()
            for i in range(12):  # three times the threads: the rest wait in the backlog
                s = socket.create_connection(("127.0.0.1", port), timeout=10)
                socks.append(s)
                s.sendall(partial[i % 3])
            peak = base
            closed = 0
            for s in socks:
                # The server closes each without an answer once it has stalled for 0.5 s.
                assert s.recv(1024) == b""
                closed += 1
                peak = max(peak, live_threads())
            elapsed = time.monotonic() - t0
        finally:
            for s in socks:
                s.close()
        assert closed == 12 and peak <= base + 4, (peak, base)
        assert 1.0 < elapsed < 6, elapsed  # 3 rounds of 4 at 0.5 s each
        assert request(port) == 200  # and it still serves


def closed_by_peer(s: socket.socket) -> bool:
    if not select.select([s], [], [], 0)[0]:
        return False
    try:
        return s.recv(1024) == b""
    except ConnectionResetError:
        return True


def test_a_dripped_request_head_is_cut_off(folder):
    """One byte every 0.1 s never stalls a read for 0.5 s, but the head must come in 0.5 s."""
    with ViewerServer(folder, timeout=0.5).start() as server:
        data = f"GET /package/a.json HTTP/1.1\r\nHost: 127.0.0.1:{server.port}\r\n\r\n".encode()
        with socket.create_connection(("127.0.0.1", server.port), timeout=10) as s:
            t0 = time.monotonic()
            sent = 0
            while sent < len(data) and not closed_by_peer(s):
                try:
                    s.sendall(data[sent : sent + 1])
                except OSError:  # broken pipe, reset: closed
                    break
                sent += 1
                time.sleep(0.1)
            elapsed = time.monotonic() - t0
        assert sent < len(data) and elapsed < 2, (sent, elapsed)


def test_http_0_9_is_refused(folder):
    with ViewerServer(folder).start() as server:
        host = f"Host: 127.0.0.1:{server.port}\r\n".encode()
        for data in (b"GET /\r\n", b"GET /package/a.json\r\n" + host + b"\r\n"):
            status, headers, body = parse(exchange(server.port, data))
            assert status == 505 and b'"a": 1' not in body and b"<canvas" not in body
            assert headers["x-content-type-options"] == "nosniff"


REFUSED = [
    ("GET /nothing.json HTTP/1.1\r\n{host}\r\n", 404),
    ("HEAD /nothing.json HTTP/1.1\r\n{host}\r\n", 404),
    ("BREW / HTTP/1.1\r\n{host}\r\n", 501),
    ("POST /package/a.json HTTP/1.1\r\n{host}Content-Length: 2\r\n\r\n{{}}", 501),
    ("GET / HTTP/x.y\r\n{host}\r\n", 400),
    ("GET / HTTP/1.1 extra\r\n{host}\r\n", 400),
    ("GET /<script> HTTP/1.1 <b>\r\n{host}\r\n", 400),
    ("GET\r\n\r\n", 400),
    ("GET /package/a.json HTTP/1.1\r\nHost: attacker.example\r\n\r\n", 403),
    ("GET /package/%ff.json HTTP/1.1\r\n{host}\r\n", 400),
    ("GET /" + "a" * 70000 + " HTTP/1.1\r\n{host}\r\n", 414),
    ("HEAD /" + "a" * 70000 + " HTTP/1.1\r\n{host}\r\n", 414),
    ("GET / HTTP/1.1\r\n{host}X: " + "a" * 70000 + "\r\n\r\n", 431),
    ("GET / HTTP/1.1\r\n{host}" + "X: a\r\n" * 101 + "\r\n", 431),
    ("GET / HTTP/2.0\r\n{host}\r\n", 505),
    ("HEAD / HTTP/2.0\r\n{host}\r\n", 505),
]


@pytest.fixture(scope="module")
def one_server(tmp_path_factory):
    folder = tmp_path_factory.mktemp("served")
    (folder / "a.json").write_text('{"a": 1}')
    with ViewerServer(folder).start() as server:
        yield server


@pytest.mark.parametrize(("data", "want"), REFUSED, ids=[str(w) for _, w in REFUSED])
def test_every_refusal_carries_the_security_headers(one_server, data, want):
    raw = data.format(host=f"Host: 127.0.0.1:{one_server.port}\r\n").encode()
    status, headers, body = parse(exchange(one_server.port, raw))
    assert status == want
    for k, v in SECURITY_HEADERS.items():
        assert headers.get(k.lower()) == v, (k, headers)
    assert headers["content-type"] == "text/html; charset=utf-8"
    if raw.startswith(b"HEAD"):
        assert body == b""
        return
    assert int(headers["content-length"]) == len(body) and b"btfquilt viewer" in body
    # The page names the status and nothing of the request (the stdlib's pages quote it).
    message = re.search(rb'<p id="error">(.*)</p>', body)
    assert message, body
    if want == 403:
        assert message.group(1) == b"expected a request to the loopback address"
    else:
        assert message.group(1).startswith(str(want).encode()), body
    for word in (b"attacker", b"aaaa", b"extra", b"BREW", b"x.y", b"script", b"%ff", b"2.0"):
        assert word not in body, (word, body)


def test_view_removes_the_folders_of_dead_views_only(tmp_path, monkeypatch):
    """What a kill -9 left (``btfquilt-view-HOST-PID-XXXXXXXX`` of a dead PID on this host) is
    removed by the next `view`, even one that fails; nothing else is touched."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    dead, alive, host = dead_pid(), os.getpid(), HOST_TAG
    other = "000000" if host != "000000" else "111111"
    v = f"btfquilt-view-{host}"
    keep = [f"{v}-{alive}-abcd1234", f"{v}-1-abcd1234",  # live processes
            f"btfquilt-view-{other}-{dead}-abcd1234",  # another host's (its pids are not ours)
            f"{v}-{dead}", f"{v}-{dead}-abcd123", f"{v}-{dead}-abcd12345", f"{v}-{dead}-abcd.234",
            f"{v}-{dead}-ABCD1234", f"{v}-{dead}x-abcd1234", f"x{v}-{dead}-abcd1234",
            f"{v}--{dead}-abcd1234", f"{v}-0{dead}-abcd1234", f"btfquilt-view-{dead}-abcd1234",
            "btfquilt-view-abcd1234"]  # fmt: skip
    gone = [f"{v}-{dead}-abcd1234", f"{v}-{dead}-ab_12z9q"]
    for name in keep + gone:
        (tmp_path / name).mkdir()
        (tmp_path / name / "u_coeffs.bin").write_bytes(b"x")
    (tmp_path / f"{v}-{dead}-file0000").write_text("a file, not a folder")
    target = tmp_path / "target"
    target.mkdir()
    (tmp_path / f"{v}-{dead}-link0000").symlink_to(target, target_is_directory=True)
    (target / "kept").write_text("")
    assert main(["view", str(tmp_path / "missing.btfc"), "--no-browser"]) == 2
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([*keep, f"{v}-{dead}-file0000", f"{v}-{dead}-link0000", "target"])
    assert (target / "kept").exists() and (tmp_path / keep[0] / "u_coeffs.bin").exists()


def test_view_removes_its_folder_when_stopped_while_building(material, tmp_path, monkeypatch):
    """SIGTERM while the package is written: the folder goes, the command says it was stopped."""
    from btfquilt.viewer import commands

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    written = []

    def write_and_stop(folder: Path, inputs, **options) -> None:
        (folder / "u_coeffs.bin").write_bytes(b"x" * 1000)
        written.append(folder)
        raise Terminated(signal.SIGTERM)

    monkeypatch.setattr(commands, "write_package_of", write_and_stop)
    assert main(["view", str(material.bundle), "--no-browser"]) == 128 + signal.SIGTERM
    assert len(written) == 1 and written[0].parent == tmp_path
    assert written[0].name.startswith(f"btfquilt-view-{HOST_TAG}-{os.getpid()}-")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=["SIGINT", "SIGTERM", "SIGHUP"]
)
def test_view_stops_and_removes_its_folder_on_ctrl_c_sigterm_and_sighup(material, tmp_path, sig):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    stale = tmp / f"btfquilt-view-{HOST_TAG}-{dead_pid()}-stale000"  # a kill -9 leftover
    stale.mkdir()
    env = {**os.environ, "DISPLAY": "", "TMPDIR": str(tmp)}
    cmd = [sys.executable, "-m", "btfquilt", "view", str(material.bundle), "--no-browser"]

    def default_signals() -> None:  # as a terminal starts it, whatever the test run ignores
        for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(s, signal.SIG_DFL)

    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, preexec_fn=default_signals)  # fmt: skip
    guard = threading.Timer(120, proc.kill)  # a hung child cannot hang the test
    guard.start()
    try:
        line = proc.stdout.readline()
        assert "http://127.0.0.1:" in line, (line, proc.stderr.read() if proc.poll() else "")
        serving = [p.name for p in tmp.iterdir()]  # the stale one is gone already
        assert len(serving) == 1 and serving[0].startswith(f"btfquilt-view-{HOST_TAG}-{proc.pid}-")
        url = re.search(r"http://127\.0\.0\.1:\d+/", line)[0]
        with urllib.request.urlopen(url + "package/material.json", timeout=30):
            pass  # answered once the package is written
        assert (tmp / serving[0] / "material.json").is_file()
        proc.send_signal(sig)
        assert proc.wait(timeout=30) == 0, proc.stderr.read()  # the way to stop it
        assert "stopped" in proc.stdout.read()
    finally:
        guard.cancel()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()
    assert list(tmp.iterdir()) == []
