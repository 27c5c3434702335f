"""The wavefront path tracer of the vectorized Mitsuba variants (LLVM, CUDA): one kernel renders
one view under many lights, a lane per (texel, sample) whose path serves every light.

``mi.render`` traces and launches a kernel per image, whose cost per call outweighs the work of
a small image; here all the lights of a view share one launch and one set of camera paths. The
estimator is the one of Mitsuba's ``path`` integrator for delta lights, run for each light on the
same path: next-event estimation towards each directional light at every vertex (a sampled ray
cannot hit such a light), the BSDF sampled for the next bounce, Russian roulette from
``RR_DEPTH`` on as Mitsuba's. So each light's image is unbiased with the variance it would have
alone, and the lights' noise is correlated (tests/test_mitsuba.py).

Imported only once a variant is set (:func:`btfquilt.sample.mitsuba.choose_variant`).
"""

from __future__ import annotations

import importlib
from typing import Any

try:
    dr: Any = importlib.import_module("drjit")
    mi: Any = importlib.import_module("mitsuba")
    _syntax: Any = dr.syntax
except ImportError:  # importable without Mitsuba (the doctests import every module)
    dr = mi = None
    _syntax = lambda f: f  # noqa: E731

#: Bounce from which paths are continued at random (Mitsuba's path integrator's rr_depth).
RR_DEPTH = 5


@_syntax
def trace_view(
    scene: Any,
    n: int,
    spp: int,
    lights: Any,
    n_lights: int,
    view: Any,
    top: Any,
    seed: Any,
    limit: Any,
) -> Any:
    """Radiance of one view under ``n_lights`` directional lights of unit irradiance: three
    Float arrays (R, G, B) of (light, row, col).

    ``lights``: a Vector3f of the light directions; ``view``, ``top`` (the height rays leave
    from), ``seed`` and ``limit`` (the longest path in segments) opaque, so that one compiled
    kernel serves every view and depth. Each lane adds its
    light into slots of its own, (light, texel, sample), so the sums do not depend on the order
    in which threads run; a texel's samples are then summed as a block.
    """
    n_px = n * n
    lanes = n_px * spp
    idx = dr.arange(mi.UInt32, lanes)
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(seed, lanes)
    pix = idx // spp
    row = pix // n
    col = pix % n
    # A uniform point in the texel's square of the patch [-1, 1]^2 (a box filter).
    x = -1.0 + 2.0 * (mi.Float(col) + sampler.next_1d()) / n
    y = 1.0 - 2.0 * (mi.Float(row) + sampler.next_1d()) / n
    # Rectified: the ray leaves from height top along -view and crosses z = 0 at (x, y).
    ray = mi.Ray3f(mi.Point3f(x + top * view.x / view.z, y + top * view.y / view.z, top), -view)
    out = [dr.zeros(mi.Float, n_lights * lanes) for _ in range(3)]
    throughput = mi.Spectrum(1.0)
    eta = mi.Float(1.0)
    active = mi.Bool(True)
    depth = mi.UInt32(0)
    ctx = mi.BSDFContext()
    while active:
        si = scene.ray_intersect(ray, active)
        active &= si.is_valid()
        depth += 1
        bsdf = si.bsdf(ray)
        # The path camera -> ... -> here -> light has depth + 1 segments.
        nee = active & (depth + 1 <= limit)
        li = mi.UInt32(0)
        while nee & (li < n_lights):
            to_light = dr.gather(mi.Vector3f, lights, li)
            lit = ~scene.ray_test(si.spawn_ray(to_light))
            f = bsdf.eval(ctx, si, si.to_local(to_light), lit)  # the cosine included
            value = dr.select(lit, throughput * f, 0.0)
            slot = li * lanes + idx
            for c in range(3):
                dr.scatter_add(out[c], value[c], slot, lit)
            li += 1
        bs, weight = bsdf.sample(ctx, si, sampler.next_1d(), sampler.next_2d(), active)
        throughput *= weight
        eta *= bs.eta
        ray = si.spawn_ray(si.to_world(bs.wo))
        q_rr = dr.minimum(dr.max(throughput) * dr.square(eta), 0.95)
        roulette = depth >= RR_DEPTH
        survive = sampler.next_1d() < q_rr
        throughput = dr.select(roulette, throughput / q_rr, throughput)
        active &= ~roulette | survive
        active &= depth + 2 <= limit
        active &= dr.max(throughput) > 0.0
    dr.eval(out)  # one launch for the three channels, then their sums
    return [dr.block_sum(out[c], spp) / spp for c in range(3)]
