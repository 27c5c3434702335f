"""One compression job as the CLI runs it: compress, write the bundle, measure (all samples,
held-out lights next to the raw-interpolation ceiling, by elevation), report."""

from __future__ import annotations

import contextlib
import os
import re
import socket
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import BUNDLE, check_output
from ..btf import BTF, store_bytes
from ..errors import BtfquiltError
from .bundle import save_bundle
from .config import (
    RATIO_DEFINITION,
    CompressionConfig,
    compression_ratio,
    payload_bytes,
    resolve,
)
from .memory import compress
from .metrics import holdout_split, interpolation_errors, model_errors

__all__ = [
    "compress_bundles",
    "compress_to_bundle",
    "compressor",
    "heldout_psnr",
    "scheduler_address",
]

#: Seconds to reach a Dask scheduler (a TCP connection first, then Dask's handshake).
CONNECT_TIMEOUT = 5.0
_ADDRESS = re.compile(
    r"(?:(?P<scheme>tcp|tls)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(?P<port>[0-9]{1,5})"
)


def scheduler_address(text: str) -> tuple[str, str, int]:
    """``tcp://HOST:PORT`` (or ``tls://``, or ``HOST:PORT``) as (the address for Dask, host,
    port); anything else is refused at once, before Dask is imported."""
    m = _ADDRESS.fullmatch(text.strip())
    if m is None or not 1 <= int(m["port"]) <= 65535:
        raise BtfquiltError(
            f"expected 'threads' or a Dask scheduler address tcp://HOST:PORT, got {text!r}"[:200],
            field="--scheduler",
        )
    host, port = m["host"], int(m["port"])
    return f"{m['scheme'] or 'tcp'}://{host}:{port}", host.strip("[]"), port


@contextlib.contextmanager
def compressor(
    scheduler: str | None = None, tile: int | None = None
) -> Iterator[Callable[..., Any]]:
    """The compression function to use, as ``fn(btf, config, light_index=..., progress=...)``.

    ``scheduler``: None, the in-memory path (:func:`~.memory.compress`, fastest while the light
    coefficients fit in memory); ``"threads"``, the tiled path (:mod:`.tiled`) on Dask's
    threaded scheduler, in memory bounded by the tile; or the address of a
    ``dask.distributed`` scheduler (``tcp://host:8786``), the tiled path on its cluster.
    """
    if scheduler is None and tile is None:
        yield compress
        return
    from .tiled import compress_tiled

    if scheduler in (None, "threads"):
        yield lambda btf, config, **kw: compress_tiled(btf, config, tile=tile, **kw)
        return
    address, host, port = scheduler_address(scheduler)
    try:  # a plain connection first: refused or unreachable in seconds, without Dask's retries
        probe = socket.create_connection((host, port), timeout=CONNECT_TIMEOUT)
    except OSError as e:
        raise BtfquiltError(
            f"cannot reach the Dask scheduler at {scheduler!r} ({e.strerror or e})",
            field="--scheduler",
        ) from None
    with probe:  # a Dask scheduler greets first; Dask's client would wait for ever
        try:
            greeted = address.startswith("tls://") or bool(probe.recv(1))
        except OSError:
            greeted = False
    if not greeted:
        raise BtfquiltError(
            f"cannot connect to the Dask scheduler at {scheduler!r} (no Dask greeting in "
            f"{CONNECT_TIMEOUT:.0f} s: not a Dask scheduler?)",
            field="--scheduler",
        )
    with _quiet_dask():
        client = _connect(scheduler, address)
        try:
            yield lambda btf, config, **kw: compress_tiled(
                btf, config, tile=tile, client=client, **kw
            )
        finally:
            with contextlib.suppress(Exception):  # a scheduler that is gone: nothing to close
                client.close(timeout=CONNECT_TIMEOUT)


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    """Dask's own log lines (a lost connection, its retries) held back: the command says what
    went wrong on one line."""
    import logging

    import distributed  # noqa: F401  (its import sets its loggers' levels)

    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] == "distributed"]
    logs = [logging.getLogger(n) for n in ["distributed", *names]]
    levels = [log.level for log in logs]
    for log in logs:
        log.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for log, level in zip(logs, levels, strict=True):
            log.setLevel(level)


def _version() -> str:
    from importlib.metadata import version

    return version("btfquilt")


def _connect(scheduler: str, address: str) -> Any:
    """A client of the scheduler at ``address`` that has workers running this btfquilt."""
    from importlib.metadata import version

    from distributed import Client

    try:
        client = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as e:
        why = (
            f"no answer in {CONNECT_TIMEOUT:.0f} s"
            if isinstance(e, TimeoutError)
            else "it does not speak Dask's protocol"
        )
        raise BtfquiltError(
            f"cannot connect to the Dask scheduler at {scheduler!r} ({why})", field="--scheduler"
        ) from None
    try:
        try:
            client.wait_for_workers(1, timeout=CONNECT_TIMEOUT)
        except TimeoutError:
            raise BtfquiltError(
                f"the Dask scheduler at {scheduler!r} has no workers (waited "
                f"{CONNECT_TIMEOUT:.0f} s); start some with `dask worker {address}`",
                field="--scheduler",
            ) from None
        # importlib's function, not ours: a worker without btfquilt can still run it.
        found = client.run(version, "btfquilt", on_error="return")
        ours = _version()
        other = {w: v if isinstance(v, str) else "none" for w, v in found.items() if v != ours}
        if other:
            worker, theirs = sorted(other.items())[0]
            raise BtfquiltError(
                f"{len(other)} of {len(found)} workers run another btfquilt (worker {worker}: "
                f"{theirs}, here: {ours}); every worker needs this version",
                field="--scheduler",
            )
    except BaseException:
        with contextlib.suppress(Exception):
            client.close(timeout=CONNECT_TIMEOUT)
        raise
    return client


def heldout_psnr(
    btf: BTF,
    config: CompressionConfig,
    compress: Callable[..., Any] = compress,
    progress: bool | None = None,
) -> float:
    """PSNR at the held-out lights of :func:`~.metrics.holdout_split` of ``config`` fitted on
    the others."""
    fit, held = holdout_split(btf.lights)
    model = compress(btf, config, light_index=fit.tolist(), progress=progress)
    return round(model_errors(model, btf, held, progress).psnr(), 3)


def compress_to_bundle(
    btf: BTF,
    config: CompressionConfig,
    out: str | os.PathLike[str],
    *,
    holdout: bool = True,
    force: bool = False,
    progress: bool | None = None,
    scheduler: str | None = None,
    tile: int | None = None,
) -> dict[str, Any]:
    """Compress ``btf``, write the bundle ``out`` and return the report (JSON-serializable).

    ``scheduler`` and ``tile`` choose the path, see :func:`compressor`.
    """
    check_output(out, force, BUNDLE)
    with compressor(scheduler, tile) as run:
        return _compress_to_bundle(btf, config, out, run, holdout, force, progress)


def compress_bundles(
    jobs: Sequence[tuple[str, Path]],
    config: CompressionConfig,
    *,
    said: Callable[[str, dict[str, Any] | BtfquiltError], None],
    holdout: bool = True,
    force: bool = False,
    progress: bool | None = None,
    scheduler: str | None = None,
    tile: int | None = None,
) -> list[str]:
    """Compress each store ``(input, bundle)`` of ``jobs`` in turn on one scheduler (one
    connection to a cluster); ``said(input, report or error)`` as each ends. A material that
    fails does not stop the others; a cluster that is lost does (the error is raised). Returns
    the inputs that failed."""
    from ..btf import open_btf

    failed = []
    with compressor(scheduler, tile) as run:
        for src, out in jobs:
            try:
                check_output(out, force, BUNDLE)
                btf = open_btf(src)
                report = _compress_to_bundle(btf, config, out, run, holdout, force, progress)
            except BtfquiltError as e:
                if e.field == "--scheduler":  # the cluster is gone: so is every other's
                    raise
                failed.append(src)
                said(src, e)
            else:
                said(src, report)
    return failed


def _compress_to_bundle(
    btf: BTF,
    config: CompressionConfig,
    out: str | os.PathLike[str],
    compress: Callable[..., Any],
    holdout: bool,
    force: bool,
    progress: bool | None,
) -> dict[str, Any]:
    t0 = time.perf_counter()
    model = compress(btf, config, progress=progress)
    seconds = time.perf_counter() - t0
    t1 = time.perf_counter()
    errors = model_errors(model, btf, progress=progress)
    payload = payload_bytes(model.config, btf.shape)
    report: dict[str, Any] = {
        "input": str(btf.path) if btf.path else btf.name,
        "shape": list(btf.shape),
        "config": resolve(config, btf.shape).as_dict(),
        "input_bytes_dense_8bit": int(np.prod(btf.shape)),
        "payload_bytes": payload,
        "ratio": compression_ratio(btf.shape, payload),
        "ratio_definition": RATIO_DEFINITION,
    }
    summary = errors.summary()
    report["psnr"] = summary["psnr"]
    report["rmse_linear"] = summary["rmse_linear"]
    if holdout:
        fit, held = holdout_split(btf.lights)
        if len(held) and len(fit) >= config.light_basis.count:
            report["psnr_heldout"] = heldout_psnr(btf, config, compress, progress)
            ceiling = interpolation_errors(btf, fit, held, progress).psnr()
            report["psnr_heldout_raw_interpolation"] = round(ceiling, 3)
            report["heldout_lights"] = len(held)
    report["psnr_by_light_theta"] = summary["psnr_by_light_theta"]
    report["psnr_by_view_theta"] = summary["psnr_by_view_theta"]
    report["shader_cost"] = model.shader_cost()
    report["seconds_compress"] = round(seconds, 3)
    report["seconds_evaluate"] = round(time.perf_counter() - t1, 3)
    metrics = {k: v for k, v in report.items() if k not in ("input", "ratio_definition")}
    if btf.path is not None:  # where the viewer finds the dense sample again
        model = replace(model, provenance={**model.provenance, "input": str(btf.path.resolve())})
    path = save_bundle(model, out, force=force, extra={"metrics": metrics})
    report["output"] = str(path)
    report["output_bytes"] = store_bytes(Path(path))  # the whole folder, manifest included
    return report
