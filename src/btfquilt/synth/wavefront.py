"""Patches placed on several threads at once, in a wavefront.

Rows of patches are dealt out to the threads in turn; a patch waits only for the patches of the
row above that lie within a texel of it (:func:`waits_for`), so that no two patches placed at
once read or write the same texels, and the rows go down the map in a wavefront. Every patch
then sees the same output as in raster order: the map does not depend on the threads. The
compiled kernels release the interpreter lock; the Python between them holds it, so threads pay
only where a patch's search costs enough (:func:`default_threads`).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Sequence

__all__ = ["MAX_THREADS", "THREADED_COST", "default_threads", "place_in_wavefront", "waits_for"]

#: Threads placing patches, one row each: with a row waiting only for the patches above it, the
#: rows go down the map in a wavefront.
MAX_THREADS = 4
#: The estimated cost of a patch's search (:meth:`.PatchSearch.estimate`, units of about 0.1 ns)
#: from which threads pay: below it the Python between the compiled calls, which holds the
#: interpreter lock, dominates, and one thread is faster.
THREADED_COST = 1.4e6


def default_threads(cost: float | None = None) -> int:
    """Cores this process may run on, at most :data:`MAX_THREADS`; one where a patch's search
    is estimated at a ``cost`` below :data:`THREADED_COST`."""
    if cost is not None and cost < THREADED_COST:
        return 1
    return max(1, min(MAX_THREADS, len(os.sched_getaffinity(0))))


def waits_for(xs: Sequence[int], patch: int, wrap: bool) -> list[int]:
    """For each column of ``patch``-texel patches at ``xs``, how many patches of the row above
    must be placed before it: all within a texel of it (where rows wrap around, as a tileable
    map's do, the whole row)."""
    n = len(xs)
    if wrap:
        return [n] * n
    return [next((i for i, x in enumerate(xs) if x > xc + patch), n) for xc in xs]


def place_in_wavefront(
    r0: int,
    r1: int,
    need: Sequence[int],
    threads: int,
    place: Callable[[int, int], None],
    report: Callable[[int], None],
) -> int:
    """Call ``place(r, c)`` for the patches of rows ``r0`` .. ``r1`` - 1 (the rows above are
    placed) and columns 0 .. len(``need``) - 1: row r on thread (r - r0) mod ``threads`` (thread
    0 the caller's, where an interrupt arrives), patch (r, c) once ``need[c]`` patches of row
    r - 1 are placed.

    ``report(n)`` is called on the caller's thread with the number of patches placed so far.
    The first error of any thread stops them all and is raised. Returns the patches placed.
    """
    n = len(need)
    done = dict.fromkeys(range(r0 - 1, r1), 0)
    done[r0 - 1] = n
    placed = 0
    cv = threading.Condition()
    stop: list[BaseException | None] = []  # set: every thread returns at its next patch

    def work(t: int) -> None:
        nonlocal placed
        for r in range(r0 + t, r1, threads):
            for c in range(n):
                with cv:
                    while done[r - 1] < need[c] and not stop:
                        cv.wait()
                    if stop:
                        return
                place(r, c)
                with cv:
                    done[r] = c + 1
                    placed += 1
                    cv.notify_all()
                if t == 0:
                    report(placed)

    def helper(t: int) -> None:
        try:
            work(t)
        except BaseException as e:
            with cv:
                stop.append(e)
                cv.notify_all()

    helpers = [threading.Thread(target=helper, args=(t,)) for t in range(1, min(threads, r1 - r0))]
    for th in helpers:
        th.start()
    try:
        work(0)
        for th in helpers:
            th.join()
    finally:
        with cv:
            stop.append(None)
            cv.notify_all()
        for th in helpers:
            th.join()
    errors = [e for e in stop if e is not None]
    if errors:
        raise errors[0]
    report(placed)
    return placed
