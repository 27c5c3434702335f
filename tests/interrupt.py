"""Children that Ctrl-C reaches, whatever the test run inherited, and the line that says they are
at work.

A shell starts background jobs with SIGINT ignored, and a Python child keeps an ignored SIGINT
(as it should: that is how background jobs ignore the terminal's Ctrl-C). The tests that send
Ctrl-C (or SIGTERM, SIGHUP) to the command start it with the default dispositions, as a
terminal would. :class:`OnTerminal` also gives it a terminal: its progress bars show there, and
a test signals it once a bar says how far it got, not after a guessed sleep. Every child is
killed when its test ends, however it ends.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import pty
import re
import signal
import struct
import subprocess
import sys
import termios
import threading
import time
from collections.abc import Callable, Iterator

import pytest

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def dead_pid() -> int:
    """The pid of a process that has just exited (skips the test if it was taken again)."""
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    try:
        os.kill(p.pid, 0)
    except ProcessLookupError:
        return p.pid
    pytest.skip(f"pid {p.pid} was taken again at once")


def default_stop_signals() -> None:
    """In a child: the stop signals' default actions (pytest-xdist's workers ignore Ctrl-C, and
    an ignored signal stays ignored across exec)."""
    for s in STOP_SIGNALS:
        signal.signal(s, signal.SIG_DFL)


@contextlib.contextmanager
def interruptible(cmd: list[str], **kw) -> Iterator[subprocess.Popen]:
    """``subprocess.Popen(cmd, **kw)`` with the stop signals at their default disposition in
    the child, killed (if still running) and its pipes closed when the block ends."""
    proc = subprocess.Popen(cmd, preexec_fn=default_stop_signals, **kw)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        for pipe in (proc.stdin, proc.stdout, proc.stderr):
            if pipe is not None:
                pipe.close()


class OnTerminal:
    """``cmd`` run as from a terminal: stdout and stderr on a pseudo-terminal (100 columns), so
    that progress bars show; the stop signals at their default disposition. What it writes is
    collected as it comes (``output``). A context manager: the child is killed when it ends."""

    def __init__(self, cmd: list[str], **kw) -> None:
        self.cmd = cmd
        master, slave = pty.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
        try:
            self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=slave,
                                         stderr=slave, preexec_fn=default_stop_signals,
                                         **kw)  # fmt: skip
        except BaseException:
            os.close(master)
            raise
        finally:
            os.close(slave)
        self._master = master
        self._chunks: list[str] = []
        self._ended = False
        self._changed = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    @property
    def output(self) -> str:
        with self._changed:
            return "".join(self._chunks)

    def _read(self) -> None:
        while True:
            try:
                chunk = os.read(self._master, 65536)
            except OSError:  # EIO: the child and every copy of its terminal are gone
                chunk = b""
            with self._changed:
                if chunk:
                    self._chunks.append(chunk.decode(errors="replace"))
                else:
                    self._ended = True
                self._changed.notify_all()
            if not chunk:
                return

    def wait_for(
        self, pattern: str, until: Callable[[re.Match[str]], bool] = bool, timeout: float = 60
    ) -> re.Match[str]:
        """The first match of ``pattern`` in the output for which ``until`` holds; an
        AssertionError if the child ends first or ``timeout`` seconds pass."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        with self._changed:
            while True:
                text = "".join(self._chunks)
                for m in rx.finditer(text):
                    if until(m):
                        return m
                left = deadline - time.monotonic()
                if self._ended or left <= 0:
                    why = "ended" if self._ended else f"still running after {timeout} s"
                    raise AssertionError(f"{self.cmd}: no {pattern!r}, {why}: {text[-3000:]!r}")
                self._changed.wait(left)

    def send_signal(self, signum: int) -> None:
        self.proc.send_signal(signum)

    def finish(self, timeout: float = 60) -> tuple[int, str]:
        """Its exit status and all it wrote, once it has ended (within ``timeout`` seconds)."""
        code = self.proc.wait(timeout)
        self._reader.join(timeout)
        return code, self.output

    def __enter__(self) -> OnTerminal:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        self._reader.join(10)
        os.close(self._master)


def bar_count(name: str, at_least: int | Callable[[int], int] = 1) -> tuple[str, Callable]:
    """``wait_for`` arguments: the progress bar ``name`` shows a count of ``at_least`` (a number,
    or one computed from the bar's total)."""
    pattern = rf"{re.escape(name)}[^\r\n|]*\|[^|\r\n]*\| *(\d+)/(\d+) "

    def until(m: re.Match[str]) -> bool:
        done, total = int(m.group(1)), int(m.group(2))
        return done >= (at_least(total) if callable(at_least) else at_least)

    return pattern, until
