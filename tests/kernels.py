"""btfquilt's compiled kernels, loaded from numba's on-disk cache before they are first called."""

from __future__ import annotations

import importlib
from pathlib import Path


def load_cached_kernels(parallel: bool = True) -> None:
    """Every signature in numba's cache of every kernel module of btfquilt, loaded as a first
    call would load it (a kernel not in the cache yet compiles where it is first called).
    ``parallel=False`` leaves out the parallel kernels: loading one starts numba's threading
    layer (OpenMP), after which a forked child that uses it is stopped."""
    from numba.core.dispatcher import Dispatcher

    import btfquilt

    root = Path(btfquilt.__file__).parent
    for path in sorted(root.rglob("*.py")):
        source = path.read_text()
        if "@njit" not in source and "numba.njit" not in source:
            continue
        parts = path.relative_to(root).with_suffix("").parts
        module = importlib.import_module(".".join(("btfquilt", *parts)))
        for kernel in vars(module).values():
            index = getattr(getattr(kernel, "_cache", None), "_cache_file", None)
            if not isinstance(kernel, Dispatcher) or index is None:
                continue
            if not parallel and kernel.targetoptions.get("parallel"):
                continue
            codegen = kernel.targetctx.codegen().magic_tuple()
            for signature, machine, *_ in index._load_index():
                if machine == codegen:
                    kernel.compile(signature)
