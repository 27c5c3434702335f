"""Make, compress, synthesize and render bidirectional texture functions (BTFs).

The command line, ``btfquilt SUBCOMMAND ...``: each subcommand parses, calls the library, reports.
One module per stage registers its subcommands (:mod:`.btf`, :mod:`.compress`, :mod:`.synth`,
:mod:`.render`, :mod:`.viewer`, :mod:`.demo`; shared argument types in :mod:`._args`), and
imports the library only when a command runs, so that ``btfquilt --help`` loads none of it.

Expected failures (:class:`~btfquilt.errors.BtfquiltError`), and errors of the machine
(OSError: a full disk, a read-only folder), print one line and exit 2; warnings
(:class:`~btfquilt.errors.BtfquiltWarning`) print one line each and the command goes on.
Ctrl-C, SIGTERM and SIGHUP stop cleanly (exit 128 + the signal: 130, 143, 129), leaving no
partial output. Numbers given as options are checked when they are parsed (finite, within
range). When the reader of stdout goes away (``btfquilt info X | head -1``) the command ends
quietly with exit 1: its output was not all delivered.
"""

from __future__ import annotations

import argparse
import errno
import json
import os
import sys
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from .. import __version__
from .._atomic import interrupt_status
from .._progress import ctrl_c_checked
from ..errors import BtfquiltError, BtfquiltWarning
from . import btf, compress, demo, render, synth, viewer
from ._args import Parser

__all__ = ["main", "parser"]


def parser() -> argparse.ArgumentParser:
    p = Parser(prog="btfquilt", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"btfquilt {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in (
        btf.add_sample,
        btf.add_import,
        btf.add_info,
        btf.add_preview,
        synth.add_quilt_image,
        synth.add_synthesize,
        btf.add_materials,
        demo.add_demo,
        compress.add_compress,
        compress.add_evaluate_compression,
        viewer.add_view,
        viewer.add_export,
        render.add_render,
    ):
        add(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        # Ctrl-C, SIGTERM and SIGHUP raise KeyboardInterrupt here, so outputs are cleaned up.
        with ctrl_c_checked(), _warnings_said(args.command):
            result = args.run(args)
    except BtfquiltError as e:
        _say(f"btfquilt {args.command}: error: {e}")
        return 2
    except KeyboardInterrupt as e:
        _say(f"btfquilt {args.command}: interrupted; unfinished outputs were removed")
        return interrupt_status(e)
    except OSError as e:  # the machine's, not the input's: a full disk, a read-only folder
        _say(f"btfquilt {args.command}: error: {_os_error(e)}")
        return 2
    try:
        _print(result, getattr(args, "json", False))
        sys.stdout.flush()
    except BrokenPipeError:  # `btfquilt info X | head -1`: the reader has gone
        _quiet_stdout()
        return 1
    return 0


def _print(result: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(result))
        return
    for key, value in result.items():
        if isinstance(value, dict):
            print(f"{key}:")
            for k, v in value.items():
                print(f"  {k}: {v}")
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            print(f"{key}:")
            for row in value:
                print("  " + "  ".join(f"{k}={v}" for k, v in row.items()))
        else:
            print(f"{key}: {value}")


@contextmanager
def _warnings_said(command: str) -> Iterator[None]:
    """The library's warnings (:class:`BtfquiltWarning`) printed as they come, one line each on
    stderr; the command goes on."""

    def show(message: Warning | str, *_args: Any, **_kw: Any) -> None:
        _say(f"btfquilt {command}: warning: {message}")

    with warnings.catch_warnings():
        warnings.simplefilter("always", BtfquiltWarning)
        warnings.showwarning = show
        yield


def _say(line: str) -> None:
    try:
        print(line, file=sys.stderr)
    except OSError:  # after SIGHUP the terminal may be gone
        pass


def _os_error(e: OSError) -> str:
    """``PATH: what`` of an OSError, as the other errors read."""
    what = e.strerror or errno.errorcode.get(e.errno or 0) or str(e) or type(e).__name__
    where = ": ".join(str(f) for f in (e.filename, e.filename2) if f is not None)
    return f"{where}: {what}" if where else what


def _quiet_stdout() -> None:
    """After a broken pipe on stdout: point it at the null device, so that the interpreter's
    flush at exit does not fail again (the Python documentation's way, in the note on SIGPIPE of
    the ``signal`` module)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # no file descriptor (captured in tests)
        pass
