"""What the whole test run makes once: pytest-xdist's workers share a folder of the run; the
first to ask for a thing makes it there while the others wait, then they all read it."""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest


def run_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder of this test run that all its processes share: under pytest-xdist the parent of
    the workers' base folders, else the base folder."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


@contextlib.contextmanager
def _exclusive(lock: Path) -> Iterator[None]:
    with open(lock, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def made_once(
    tmp_path_factory: pytest.TempPathFactory, name: str, make: Callable[[Path], object]
) -> Path:
    """``make(path)`` run once in the whole test run for ``name``, by whichever process asks
    first (the others wait for it); the path, for reading only."""
    folder = run_folder(tmp_path_factory) / f"shared-{name}"
    folder.mkdir(exist_ok=True)
    path, done = folder / name, folder / f".{name}.done"
    with _exclusive(folder / f".{name}.lock"):
        if not done.exists():
            shutil.rmtree(path, ignore_errors=True)  # what a failed try left
            make(path)
            done.touch()
    return path
