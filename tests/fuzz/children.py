"""Commands run as ``python -m btfquilt ARGS`` would run them, each in a fresh child process
under a memory limit and a time limit, forked from one server that has imported btfquilt and
loaded its compiled kernels: a child costs the command's own work, not an interpreter's start.

The server holds no thread and has touched no store, GL context, event loop or parallel kernel
(numba's OpenMP layer is not fork-safe) when it forks;
a child runs btfquilt's ``__main__`` with its own working folder, its stdin on /dev/null and
its stdout and stderr in files, and is killed when its time is up.
"""

from __future__ import annotations

import importlib
import json
import os
import pkgutil
import resource
import runpy
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path


@dataclass
class Outcome:
    returncode: int | None  # None: still running when its time was up (then killed)
    stdout: str
    stderr: str


class ForkServer:
    """The server, started on construction; a context manager that stops it."""

    def __init__(self, env: dict[str, str] | None = None) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, __file__],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        assert self.proc.stdout is not None
        if self.proc.stdout.readline() != "ready\n":
            self.__exit__()
            raise AssertionError("the fork server did not start (its error is above)")

    def run(self, argv: list[str], cwd: Path, seconds: int, memory: int) -> Outcome:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        request = {"argv": argv, "cwd": str(cwd), "seconds": seconds, "memory": memory}
        self.proc.stdin.write(json.dumps(request) + "\n")
        self.proc.stdin.flush()
        reply = self.proc.stdout.readline()
        assert reply, "the fork server ended"
        return Outcome(**json.loads(reply))

    def __enter__(self) -> ForkServer:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        if self.proc.stdout is not None:
            self.proc.stdout.close()


def _serve() -> None:
    sys.path.insert(0, str(Path(__file__).parents[1]))  # tests/, for kernels.py
    from kernels import load_cached_kernels

    import btfquilt

    for module in pkgutil.walk_packages(btfquilt.__path__, "btfquilt."):
        if module.name == "btfquilt.__main__":
            continue
        try:
            importlib.import_module(module.name)  # what any command imports, once
        except Exception:  # a command that needs it fails in its child, saying why
            continue
    load_cached_kernels(parallel=False)
    assert threading.active_count() == 1, threading.enumerate()  # nothing a fork would lose
    print("ready", flush=True)
    for line in sys.stdin:
        print(json.dumps(_one(json.loads(line))), flush=True)


def _one(request: dict) -> dict:
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        pid = os.fork()
        if pid == 0:
            _child(request, out.fileno(), err.fileno())
        deadline = time.monotonic() + request["seconds"]
        code: int | None = None
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                code = os.waitstatus_to_exitcode(status)
                break
            if time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                break
            time.sleep(0.005)
        out.seek(0)
        err.seek(0)
        return {
            "returncode": code,
            "stdout": out.read().decode(errors="replace"),
            "stderr": err.read().decode(errors="replace"),
        }


def _child(request: dict, out: int, err: int) -> None:
    """Run the command as ``python -m btfquilt`` would, then leave (never returns)."""
    code = 1
    try:
        os.dup2(os.open(os.devnull, os.O_RDONLY), 0)
        os.dup2(out, 1)
        os.dup2(err, 2)
        resource.setrlimit(resource.RLIMIT_AS, (request["memory"], request["memory"]))
        os.chdir(request["cwd"])
        sys.argv = ["btfquilt", *request["argv"]]
        try:
            runpy.run_module("btfquilt", run_name="__main__", alter_sys=True)
            code = 0
        except SystemExit as e:  # as the interpreter treats it
            if e.code is None or isinstance(e.code, int):
                code = e.code or 0
            else:
                print(e.code, file=sys.stderr)
        except BaseException:
            traceback.print_exc()
    finally:
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        os._exit(code)


if __name__ == "__main__":
    _serve()
