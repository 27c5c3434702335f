"""One compression job as the CLI runs it: compress, write the bundle, measure (all samples,
held-out lights next to the raw-interpolation ceiling, by elevation), report."""

from __future__ import annotations

import contextlib
import os
import re
import socket
import time
from collections.abc import Callable, Iterator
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

__all__ = ["compress_to_bundle", "compressor", "heldout_psnr", "scheduler_address"]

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
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT).close()
    except OSError as e:
        raise BtfquiltError(
            f"cannot reach the Dask scheduler at {scheduler!r} ({e.strerror or e})",
            field="--scheduler",
        ) from None
    from distributed import Client

    try:
        client = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as e:
        raise BtfquiltError(
            f"cannot reach the Dask scheduler at {scheduler!r} ({e})", field="--scheduler"
        ) from None
    with client:
        yield lambda btf, config, **kw: compress_tiled(btf, config, tile=tile, client=client, **kw)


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
