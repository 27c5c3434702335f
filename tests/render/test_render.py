"""The BTF program: GL against the CPU reference, the reference against the exact decode and
the dense BTF, lights, filtering through the Quilting Map, golden images."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from tolerances import (
    DENSE_FACE_TABLE_REL_RMS,
    FLOAT16_REL_RMS,
    GL_VS_CPU_TABLE8,
    GOLDEN_MEAN,
    GOLDEN_P99,
    LIGHT_TABLE_REL_RMS,
    assert_close,
)

from btfquilt.errors import BtfquiltError
from btfquilt.quilting_map import QuiltingMap
from btfquilt.render import reference
from btfquilt.render.camera import Camera, PointLight
from btfquilt.render.material import DENSE_MAX_BYTES, RenderMaterial, dense_layout
from btfquilt.render.mesh import plane, torus_knot
from btfquilt.render.renderer import Renderer

GOLDEN = Path(__file__).parent / "golden"
#: Set to 1 to write the golden images anew (``make golden``) instead of comparing with them.
UPDATE_GOLDEN = os.environ.get("BTFQUILT_UPDATE_GOLDEN") == "1"
CAMERA = Camera.orbit(20.0, 50.0, 2.6)
LIGHT = PointLight((0.5, 1.5, 0.8), 3.0)


@pytest.fixture(scope="module")
def renderers(gl_ctx, materials):
    out = {p: Renderer(m, (96, 96), gl_ctx) for p, m in materials.items()}
    yield out
    for r in out.values():
        r.release()


def gbuffer(r: Renderer, mesh, camera, lights, **kw):
    """The fragment stage's inputs, per covered pixel: st, lod, view and light vectors."""
    st = r.render(mesh, camera, lights, output="st", **kw)
    view = r.render(mesh, camera, lights, output="view", **kw)
    light = r.render(mesh, camera, lights, output="light", **kw)
    cov = view[..., 3] > 0
    lod = np.log2(np.maximum(st[cov][:, 2], st[cov][:, 3]))
    return cov, st[cov][:, :2], lod, view[cov][:, :3], light[cov][:, None, :3]


@pytest.mark.parametrize("form", ["paper", "balanced", "dense"])
@pytest.mark.parametrize("filter", ["nearest", "bilinear", "full"])
def test_gl_matches_the_cpu_reference(renderers, form, filter):
    r = renderers[form]
    kw = {"uv_scale": 2.5, "filter": filter}
    cov, st, lod, view, light = gbuffer(r, plane(), CAMERA, [LIGHT], **kw)
    assert cov.sum() > 3000
    assert (lod > 0).any() and (lod < 0).any()  # both magnified and minified pixels
    gl = r.render(plane(), CAMERA, [LIGHT], output="linear", **kw)[cov][:, :3]
    cpu = reference.radiance(r.material, st, lod, view, light, [LIGHT.radiant], filter)
    assert cpu.max() > 0.05
    if r.material.pca:  # 8-bit light tables: GL filters them at its own precision
        d = gl - cpu
        assert np.sqrt(np.mean(d**2) / np.mean(cpu**2)) < GL_VS_CPU_TABLE8["rel_rms"]
        assert np.abs(d).max() < GL_VS_CPU_TABLE8["rel_max"] * cpu.max()
    else:
        assert_close(gl, cpu, "gl_vs_cpu")


def _same_faces(a, b):
    """Per point, whether two (index, weight) lookups use the same directions."""
    return np.array(
        [set(i[w > 1e-6]) == set(j[v > 1e-6]) for i, w, j, v in zip(*a, *b, strict=True)]
    )


def test_the_dense_form_is_the_dense_btf_at_the_fragment_inputs(renderers, beetle16):
    """GL's dense form against :func:`reference.ground_truth` (the exact enclosing directions)
    on the fragment stage's own inputs: float16 rounding where the face tables pick the face
    that holds the direction, a little more near a face's edge."""
    r = renderers["dense"]
    cov, st, _, view, lvec = gbuffer(r, plane(), CAMERA, [LIGHT], filter="nearest")
    gl = r.render(plane(), CAMERA, [LIGHT], output="linear", filter="nearest")[cov][:, :3]
    light = lvec[:, 0]
    d2 = np.einsum("ni,ni->n", light, light)[:, None]
    truth = reference.ground_truth(beetle16, r.material.qmap, st, view, light)
    truth *= np.asarray(LIGHT.radiant, np.float32) / d2
    assert truth.max() > 0.05
    rel = np.sqrt(np.mean((gl - truth) ** 2)) / np.sqrt(np.mean(truth**2))
    assert rel < DENSE_FACE_TABLE_REL_RMS
    mat = r.material
    same = _same_faces(reference.view_weights(mat, view), beetle16.views.enclosing(view))
    same &= _same_faces(reference.light_weights(mat, light), beetle16.lights.enclosing(light))
    assert same.mean() > 0.8
    assert_close(gl[same], truth[same], "float16")


def test_the_dense_form_fits_webgl2_or_is_refused(beetle16, qmap):
    cols, rows, layers = dense_layout((81, 81, 64, 64, 3))  # the demo material: 7 full layers
    assert (cols * 64, rows * 64, layers) == (2048, 1920, 7)
    assert layers * rows * 64 * cols * 64 * 6 < DENSE_MAX_BYTES
    with pytest.raises(BtfquiltError, match="more than the limit of 256 MiB") as e:
        dense_layout((81, 81, 256, 256, 3))
    assert e.value.field == "data"
    with pytest.raises(BtfquiltError, match="2048-texel"):
        dense_layout((1, 1, 4096, 16, 3))
    with pytest.raises(BtfquiltError, match="limit of 1 MiB"):
        RenderMaterial.dense(beetle16, qmap, max_bytes=1 << 20)
    # On another map the atlas is shared; only the map differs.
    mat = RenderMaterial.dense(beetle16, qmap)
    raw = mat.remapped(None)
    assert raw.qmap.size == (16, 16) and raw.textures["u_dense"] is mat.textures["u_dense"]


def test_lights_add_up_and_follow_the_inverse_square_law(renderers):
    r = renderers["balanced"]
    a, b = PointLight((0.5, 1.5, 0.8), 2.0), PointLight((-1.0, 0.8, -0.3), 1.0, (1.0, 0.5, 0.2))
    both = r.render(plane(), CAMERA, [a, b], output="linear")[..., :3]
    one = r.render(plane(), CAMERA, [a], output="linear")[..., :3]
    two = r.render(plane(), CAMERA, [b], output="linear")[..., :3]
    assert_close(both, one + two, "float32")
    far = PointLight(np.array(a.position) * 2.0, 4.0)  # same direction, a quarter irradiance
    centre = r.render(plane(), Camera((0, 3, 0.01), (0, 0, 0)), [a], output="linear")
    centre_far = r.render(plane(), Camera((0, 3, 0.01), (0, 0, 0)), [far], output="linear")
    c = slice(46, 50)
    ratio = centre_far[c, c, :3].mean() / centre[c, c, :3].mean()
    assert_close(ratio, 0.5, "inverse_square")


@pytest.mark.parametrize("form", ["paper", "balanced"])
def test_reference_matches_the_exact_decode(materials, models, rng, form):
    mat, model = materials[form], models[form]
    n = 3000
    rows, cols = rng.integers(0, 16, n), rng.integers(0, 16, n)
    view = rng.normal(size=(n, 3))
    light = rng.normal(size=(n, 3))
    view[:, 2], light[:, 2] = np.abs(view[:, 2]) + 0.1, np.abs(light[:, 2]) + 0.1
    data = mat.sample_data[rows * 16 + cols]
    got = reference.evaluate(mat, data, view, light)
    want = model.evaluate(rows, cols, view, light)
    rel = np.sqrt(np.mean((got - want) ** 2)) / np.sqrt(np.mean(want**2))
    assert rel < (LIGHT_TABLE_REL_RMS if form == "balanced" else FLOAT16_REL_RMS)


@pytest.mark.parametrize("form", ["paper", "balanced"])
def test_reference_matches_the_dense_btf_within_the_compression_error(
    materials, models, beetle16, rng, form
):
    mat = materials[form]
    n = 4000
    vi, li = rng.integers(0, 81, n), rng.integers(0, 81, n)
    st = rng.random((n, 2)) * 32
    view, light = beetle16.views.vectors[vi], beetle16.lights.vectors[li]
    data = reference.Taps.at(mat, st, np.full(n, -1.0), "nearest").data(mat)
    got = reference.evaluate(mat, data, view, light)
    truth = reference.ground_truth(beetle16, mat.qmap, st, view, light)
    # Against the codec's own reconstruction at the same samples, the renderer adds little.
    recon = models[form].evaluate(
        *np.divmod(reference.Taps.at(mat, st, np.full(n, -1.0), "nearest").texels[:, 0], 16),
        view,
        light,
    )

    def psnr(a, b):
        a = reference.display(a)
        b = reference.display(b)
        return 10 * np.log10(1.0 / np.mean((a - b) ** 2))

    assert psnr(got, truth) > psnr(recon, truth) - 0.5


def test_a_light_moving_to_grazing_darkens_and_moves_highlights_as_the_dense_btf_does(
    renderers, beetle16
):
    """Per light elevation, GL against the dense BTF rendered from the same fragment inputs:
    the mean falls alike, and the bright parts (smoothed over 8x8 pixels) sit alike."""
    r = renderers["paper"]
    means, truths = [], []
    for elev in (85, 60, 40, 25):
        e = np.radians(elev)  # far away: nearly the same irradiance over the plane
        light = PointLight((5.0 * np.cos(e), 5.0 * np.sin(e), 0.0), 30.0)
        cov, st, _, view, lvec = gbuffer(r, plane(), CAMERA, [light], filter="nearest")
        gl = r.render(plane(), CAMERA, [light], output="linear", filter="nearest")[..., :3]
        d2 = np.einsum("ni,ni->n", lvec[:, 0], lvec[:, 0])[:, None]
        truth = np.zeros_like(gl)
        truth[cov] = reference.ground_truth(beetle16, r.material.qmap, st, view, lvec[:, 0])
        truth[cov] *= 30 / d2
        means.append(gl[cov].mean())
        truths.append(truth[cov].mean())
        blur_gl = gl.sum(-1).reshape(12, 8, 12, 8).mean(axis=(1, 3))
        blur_t = truth.sum(-1).reshape(12, 8, 12, 8).mean(axis=(1, 3))
        corr = np.corrcoef(blur_gl.ravel(), blur_t.ravel())[0, 1]
        assert corr > 0.85
    assert np.all(np.diff(means) < 0) and np.all(np.diff(truths) < 0)  # darker at every step
    # Close to the mean at the top light down to 40 degrees; order-4 SH overshoots nearer
    # grazing (at the measured light theta 75: 0.0067 against 0.0036 on this sample).
    assert_close(np.array(means[:3]) / means[0], np.array(truths[:3]) / truths[0], "grazing_mean")


def test_back_faces_are_culled(renderers):
    """The plane seen from below draws nothing: the BTF is defined above the surface."""
    r = renderers["balanced"]
    below = r.render(plane(), Camera.orbit(20.0, -50.0, 2.6), [LIGHT], output="linear")
    above = r.render(plane(), CAMERA, [LIGHT], output="linear")
    assert not below[..., 3].any() and above[..., 3].mean() > 0.3


def test_magnification_is_smooth_through_the_map(renderers):
    r = renderers["balanced"]
    close = Camera((0.0, 0.35, 0.05), (0.0, 0.0, 0.0), fov_y=30)
    jumps = {}
    for f in ("nearest", "bilinear"):
        img = r.render(plane(), close, [LIGHT], output="linear", filter=f)[..., :3].sum(-1)
        d = np.abs(np.diff(img, axis=1))
        jumps[f] = np.percentile(d, 99.5) / (np.median(d) + 1e-9)
    # Nearest shows blocks: few large steps, mostly flat; bilinear spreads them.
    assert jumps["bilinear"] < 0.5 * jumps["nearest"]


def test_minification_with_mips_is_close_to_a_supersampled_reference(gl_ctx, materials):
    """A plane seen from far above, the texture repeated 16 times: about 8 output texels per
    pixel. Mips come close to an 8x8 supersampled image; level 0 alone aliases."""
    mat = materials["balanced"]
    top = Camera((0.0, 8.0, 0.001), (0.0, 0.0, 0.0), fov_y=16)
    light = PointLight((0.3, 6.0, 0.5), 40.0)
    kw = {"output": "linear", "uv_scale": 16}
    with Renderer(mat, (768, 768), gl_ctx) as hi:
        ref = hi.render(plane(), top, [light], filter="bilinear", **kw)[..., :3]
    ref = ref.reshape(96, 8, 96, 8, 3).mean(axis=(1, 3))
    with Renderer(mat, (96, 96), gl_ctx) as lo:
        _, _, lod, _, _ = gbuffer(lo, plane(), top, [light], uv_scale=16)
        assert np.median(lod) > 2.0
        err = {}
        for f in ("bilinear", "full"):
            img = lo.render(plane(), top, [light], filter=f, **kw)[..., :3]
            err[f] = np.sqrt(np.mean((img - ref) ** 2))
    assert err["full"] < 0.5 * err["bilinear"]


def test_a_tileable_map_wraps_like_an_explicit_tiling(gl_ctx, materials, qmap, models):
    """UV scale 2 on the map equals the map tiled 2x2 at UV scale 1: no crack at the wrap."""
    tiled = QuiltingMap(
        np.tile(qmap.indices, (2, 2, 1)), np.tile(qmap.patch_ids, (2, 2)), dict(qmap.meta)
    )
    mat2 = RenderMaterial.build(models["balanced"], tiled)
    top = Camera((0.0, 2.4, 0.001), (0.0, 0.0, 0.0), fov_y=45)
    with (
        Renderer(materials["balanced"], (128, 128), gl_ctx) as a,
        Renderer(mat2, (128, 128), gl_ctx) as b,
    ):
        ia = a.render(plane(), top, [LIGHT], output="linear", filter="bilinear", uv_scale=2)
        ib = b.render(plane(), top, [LIGHT], output="linear", filter="bilinear")
    assert_close(ia, ib, "gl_vs_cpu")


def test_overlays_mark_the_map_and_its_seams(renderers):
    r = renderers["balanced"]
    top = Camera((0.0, 2.4, 0.001), (0.0, 0.0, 0.0), fov_y=45)
    plain = r.render(plane(), top, [LIGHT])
    seams = r.render(plane(), top, [LIGHT], overlay="seams")
    qm = r.render(plane(), top, [LIGHT], overlay="quilting-map")
    red = (seams[..., 0] > 150) & (seams[..., 1] < 100)
    assert 0.02 < red.mean() < 0.6
    assert (plain != seams).any() and (qm[..., 2] == 128).mean() > 0.3


def test_bad_arguments_get_clear_errors(renderers):
    r = renderers["balanced"]
    with pytest.raises(BtfquiltError, match="point lights"):
        r.render(plane(), CAMERA, [])
    with pytest.raises(BtfquiltError, match="point lights"):
        r.render(plane(), CAMERA, [LIGHT] * 5)
    with pytest.raises(BtfquiltError) as e:
        r.render(plane(), CAMERA, [LIGHT], filter="cubic")
    assert e.value.field == "filter"


@pytest.mark.parametrize("form", ["paper", "balanced"])
def test_golden_torus_knot(gl_ctx, materials, form, tmp_path_factory):
    with Renderer(materials[form], (160, 120), gl_ctx) as r:
        img = r.render(
            torus_knot(), Camera.orbit(30, 25, 4.0), [LIGHT], uv_scale=(8, 1), exposure=2
        )
    path = GOLDEN / f"torus-knot-{form}.png"
    if UPDATE_GOLDEN:
        Image.fromarray(img).save(path)
        return
    if not path.exists():
        pytest.fail(f"no golden image {path}: write it with `make golden`, then review and commit")
    want = np.asarray(Image.open(path).convert("RGB"))
    diff = np.abs(img.astype(int) - want.astype(int))
    if diff.mean() > GOLDEN_MEAN or np.percentile(diff, 99) > GOLDEN_P99:
        out = tmp_path_factory.mktemp("golden")
        Image.fromarray(img).save(out / "image.png")
        Image.fromarray(want).save(out / "reference.png")
        Image.fromarray(np.clip(diff * 8, 0, 255).astype(np.uint8)).save(out / "difference.png")
        pytest.fail(f"torus knot ({form}) differs from {path}: see {out}")


def test_a_view_stage_without_texel_stage_is_expanded_exactly(beetle16, rng, gl_ctx):
    from btfquilt.compress import compress, preset

    model = compress(
        beetle16, preset("paper").with_(view_stage="pca", view_components=8), progress=False
    )
    mat = RenderMaterial.build(model)
    assert not mat.pca
    n = 500
    rows, cols = rng.integers(0, 16, n), rng.integers(0, 16, n)
    view, light = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    view[:, 2], light[:, 2] = np.abs(view[:, 2]) + 0.1, np.abs(light[:, 2]) + 0.1
    got = reference.evaluate(mat, mat.sample_data[rows * 16 + cols], view, light)
    want = model.evaluate(rows, cols, view, light)
    rel = np.sqrt(np.mean((got - want) ** 2)) / np.sqrt(np.mean(want**2))
    assert rel < FLOAT16_REL_RMS
    with Renderer(mat, (32, 32), gl_ctx) as r:  # and it compiles and draws
        assert r.render(plane(), CAMERA, [LIGHT], output="linear")[..., :3].max() > 0
