"""Path-traced BTFs from Mitsuba 3 scenes (btfquilt.sample.mitsuba): the store's convention
(a white Lambertian plane reads cos(theta_l) / pi), rectified views, agreement with the
built-in sampler where interreflection is weak, Monte Carlo noise, resumable runs, and the
errors of scenes that break the conventions (docs/mitsuba.md).

scalar_rgb runs everywhere; the LLVM variant's wavefront kernel is tested too where a usable
LLVM is installed (Debian's libllvm19, see the Makefile), skipped elsewhere.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from interrupt import OnTerminal, bar_count
from tolerances import MITSUBA_FALSE_FAILURE, MITSUBA_VS_BUILTIN_REL_RMS, SPP_NOISE_RATIO

from btfquilt.directions import DirectionSet, ubo2003
from btfquilt.errors import BtfquiltError
from btfquilt.sample.materials import MaterialMaps

mitsuba = pytest.importorskip("mitsuba")

from btfquilt.sample import mitsuba as M  # noqa: E402

VARIANTS = ["scalar_rgb"] + (["llvm_ad_rgb"] if M.find_llvm() else [])


@pytest.fixture(params=VARIANTS)
def mi(request):
    return M.choose_variant(request.param)


@pytest.fixture
def scalar():
    return M.choose_variant("scalar_rgb")


def plane(mi, reflectance=1.0, mark=None, n=16):
    """A flat Lambertian plane over the patch and beyond it (a rectangle of 4 x 4 units),
    optionally with one bright texel ``mark`` (row, col) on a dark texture."""
    if mark is None:
        refl = {"type": "rgb", "value": reflectance}
    else:
        # The rectangle's texture spans it whole: 2n texels across, the patch its middle half.
        tex = np.full((2 * n, 2 * n, 3), 0.05, np.float32)
        tex[mark] = 1.0
        refl = {**M._bitmap(mi, tex), "filter_type": "nearest"}
    shape = {
        "type": "rectangle",
        "to_world": mi.ScalarTransform4f().scale([2.0, 2.0, 1.0]),
        "bsdf": {"type": "diffuse", "reflectance": refl},
    }
    return M.Scene({"plane": shape}, n, (0.0, 0.0), "plane")


def test_white_lambertian_plane_reads_cos_theta_over_pi(mi):
    """Each texel's value is an independent estimate; their mean must equal cos(theta_l) / pi
    within a z-test at the false-failure rate MITSUBA_FALSE_FAILURE over all pairs (Bonferroni),
    the standard error floored by float32 rounding. A flat plane's estimator has almost no
    variance (next-event estimation of a directional light is exact there), so this holds the
    irradiance scale and the light's frame to float precision."""
    dirs = DirectionSet.from_degrees("t", [0, 30, 60, 75], [0, 45, 200, 300])
    g = M.MitsubaGonioreflectometer(mi, plane(mi), M.RenderSettings(spp=4))
    z = _z_threshold(MITSUBA_FALSE_FAILURE / (len(dirs) ** 2 * 3))
    for i, v in enumerate(dirs.vectors):
        block = g.render_view(i, v, dirs).astype(np.float64)  # (L, H, W, 3)
        for j, light in enumerate(dirs.vectors):
            expected = light[2] / math.pi
            x = block[j].reshape(-1, 3)
            se = np.maximum(x.std(axis=0, ddof=1) / math.sqrt(len(x)), 2e-7 * expected)
            assert np.all(np.abs(x.mean(axis=0) - expected) <= z * se), (i, j, x.mean(axis=0))


def _z_threshold(alpha: float) -> float:
    """The two-sided normal quantile for a false-failure rate ``alpha``."""
    from scipy.stats import norm

    return float(norm.isf(alpha / 2))


def test_views_are_rectified_a_marked_texel_stays_put(scalar):
    """A marked texel of the reference plane lands in the same texel in all 81 views (the
    centroid of its light within 0.05 texel), as in a measured, rectified BTF."""
    mi, n = scalar, 16
    scene = plane(mi, mark=(12, 21), n=n)  # texel (4, 13) of the patch
    g = M.MitsubaGonioreflectometer(mi, scene, M.RenderSettings(spp=4, max_depth=2))
    views = ubo2003()
    top = DirectionSet.from_degrees("top", [0], [0])
    rows, cols = np.mgrid[0:n, 0:n]
    where = []
    for i, v in enumerate(views.vectors):
        img = g.render_view(i, v, top)[0, ..., 0].astype(np.float64)
        w = np.clip(img - np.median(img), 0, None)
        where.append(((w * rows).sum() / w.sum(), (w * cols).sum() / w.sum()))
    where = np.array(where)
    assert np.abs(where - where[0]).max() <= 0.05, where
    # Rows run down and columns right, as in the store: the mark's texel of the patch.
    np.testing.assert_allclose(where[0], (n - 1 - (12 - n // 2), 21 - n // 2), atol=0.05)


def gentle_maps(n=16):
    """Low relief and dark albedo (weak interreflection), both asymmetric in rows and columns,
    so that a flipped axis or light frame shows."""
    r, c = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    h = 0.6 * np.sin(2 * np.pi * c / n) + 0.3 * np.cos(4 * np.pi * r / n)
    albedo = np.stack([0.15 + 0.25 * c / n, 0.1 + 0.3 * r / n, np.full((n, n), 0.2)], -1)
    return MaterialMaps(h, albedo, np.full((n, n), 0.5), np.full((n, n, 3), 0.04), np.zeros((n, n)))


def test_mitsuba_agrees_with_the_builtin_sampler_where_interreflection_is_weak(scalar):
    """The same heightfield and maps, views and lights up to 45 degrees: within
    MITSUBA_VS_BUILTIN_REL_RMS (relative RMS per pair: the two diffuse models, Mitsuba's
    rough plastic against the built-in's, part towards grazing angles); mirrored images do
    not agree."""
    from btfquilt.sample.gonioreflectometer import Gonioreflectometer

    mi, maps = scalar, gentle_maps()
    dirs = DirectionSet.from_degrees("t", [0, 30, 30, 45, 45], [0, 0, 120, 60, 270])
    builtin = Gonioreflectometer(maps, supersample=4)
    scene = M.material_scene(mi, maps, max_theta_deg=45)
    g = M.MitsubaGonioreflectometer(mi, scene, M.RenderSettings(spp=128))

    def rel(a, b):
        return np.sqrt(((a - b) ** 2).mean(axis=(1, 2, 3)) / (a**2).mean(axis=(1, 2, 3)))

    for i, v in enumerate(dirs.vectors):
        a, b = builtin.render_view(v, dirs), g.render_view(i, v, dirs)
        assert np.all(rel(a, b) <= MITSUBA_VS_BUILTIN_REL_RMS), (i, rel(a, b))
        if i == 3:
            assert np.all(rel(a, b[:, ::-1]) > 2 * MITSUBA_VS_BUILTIN_REL_RMS)
            assert np.all(rel(a, b[:, :, ::-1]) > 2 * MITSUBA_VS_BUILTIN_REL_RMS)


def test_noise_falls_as_one_over_sqrt_spp(mi):
    """The difference between two seeds shrinks by 2 when the samples grow by 4 (within
    SPP_NOISE_RATIO: the spread of an RMS over a few thousand values)."""
    from btfquilt.sample.materials import make_material

    scene = M.material_scene(mi, make_material("pebbles", 16, 0), name="pebbles")
    dirs = DirectionSet.from_degrees("t", [20, 50, 70], [10, 100, 250])

    def rms(spp):
        a, b = (
            M.MitsubaGonioreflectometer(mi, scene, M.RenderSettings(spp=spp, seed=s)).render_view(
                0, dirs.vectors[1], dirs
            )
            for s in (1, 2)
        )
        return float(np.sqrt(((a - b) ** 2).mean()))

    ratio = rms(4) / rms(16)
    assert abs(ratio - 2.0) <= SPP_NOISE_RATIO, ratio


@pytest.mark.skipif("llvm_ad_rgb" not in VARIANTS, reason="no LLVM 16+ for Dr.Jit here")
def test_the_wavefront_kernel_agrees_with_mitsubas_path_integrator():
    """The LLVM variant's one-launch kernel against mi.render's path integrator (scalar_rgb),
    pebbles with interreflection: per light, the mean difference of the two images over the
    texels is zero within a z-test at MITSUBA_FALSE_FAILURE (each texel's difference is an
    independent draw of zero mean when the estimators agree in expectation)."""
    from btfquilt.sample.materials import make_material

    dirs = DirectionSet.from_degrees("t", [0, 40, 65, 75], [0, 30, 160, 280])
    images = []
    for variant in ("scalar_rgb", "llvm_ad_rgb"):
        mi = M.choose_variant(variant)
        scene = M.material_scene(mi, make_material("pebbles", 16, 0), name="pebbles")
        g = M.MitsubaGonioreflectometer(mi, scene, M.RenderSettings(spp=32))
        assert g.wavefront == (variant == "llvm_ad_rgb")
        images.append(g.render_view(0, dirs.vectors[2], dirs).astype(np.float64))
    z = _z_threshold(MITSUBA_FALSE_FAILURE / len(dirs))
    for j in range(len(dirs)):
        d = (images[0][j] - images[1][j]).mean(axis=-1).ravel()
        assert abs(d.mean()) <= z * d.std(ddof=1) / math.sqrt(len(d)), (j, d.mean(), d.std())
        assert images[1][j].mean() > 0


def test_integrators_and_depths_run_and_interreflection_adds_light(mi):
    """direct, path at depth 2 (direct light alone), path unbounded (Russian roulette alone
    ends paths) and volpath: finite and non-negative; on weave, light bounced between the
    threads makes path brighter than direct, and depth 2 equals direct in expectation."""
    from btfquilt.sample.materials import make_material

    scene = M.material_scene(mi, make_material("weave", 8, 0), name="weave")
    dirs = DirectionSet.from_degrees("t", [30, 60], [0, 200])
    means = {}
    for integrator, depth in (("direct", 6), ("path", 2), ("path", -1), ("volpath", 6)):
        settings = M.RenderSettings(spp=64, integrator=integrator, max_depth=depth)
        block = M.MitsubaGonioreflectometer(mi, scene, settings).render_view(
            0, dirs.vectors[0], dirs
        )
        assert np.all(np.isfinite(block)) and block.min() >= 0, (integrator, depth)
        means[integrator, depth] = float(block.mean())
    assert means["path", -1] > 1.02 * means["direct", 6], means
    assert abs(means["path", 2] / means["direct", 6] - 1) < 0.05, means


def test_auto_falls_back_to_scalar_with_one_warning(monkeypatch):
    from btfquilt.errors import BtfquiltWarning

    monkeypatch.setattr(M, "find_llvm", lambda: None)
    monkeypatch.setattr(M, "_has_cuda", lambda: False)
    with pytest.warns(BtfquiltWarning, match=r"no GPU and no LLVM 16\+ found.*scalar_rgb"):
        mi = M.choose_variant("auto")
    assert mi.variant() == "scalar_rgb"
    with pytest.raises(BtfquiltError, match="--variant: needs LLVM 16 or newer"):
        M.choose_variant("llvm_ad_rgb")


# -- runs: resume, Ctrl-C, the command line ----------------------------------------------------


def _cmd(out, *extra):
    return [
        sys.executable, "-m", "btfquilt", "sample", "--renderer", "mitsuba", "--variant",
        "scalar_rgb", "--material", "weave", "--size", "8", "--directions", "uniform-8",
        "--spp", "64", "-o", str(out), *extra,
    ]  # fmt: skip


def test_an_interrupted_run_resumes_to_the_same_store(tmp_path, monkeypatch):
    """A run stopped after 3 views keeps them; --resume renders only the rest and writes the
    store an uninterrupted run writes, byte for byte in its values."""
    from btfquilt.btf import open_btf
    from btfquilt.directions import uniform_hemisphere

    views = uniform_hemisphere(6)
    kw = dict(material="weave", size=8, settings=M.RenderSettings(spp=2), variant="scalar_rgb")
    whole = M.render_mitsuba(tmp_path / "whole.btf.zarr", views, views, **kw)
    assert whole["rendered_views"] == 6

    out = tmp_path / "x.btf.zarr"
    real = M.MitsubaGonioreflectometer.render_view
    calls = []

    def stop_at_4th(self, index, *a, **k):
        calls.append(index)
        if len(calls) == 4:
            raise KeyboardInterrupt
        return real(self, index, *a, **k)

    monkeypatch.setattr(M.MitsubaGonioreflectometer, "render_view", stop_at_4th)
    with pytest.raises(KeyboardInterrupt):
        M.render_mitsuba(out, views, views, **kw)
    monkeypatch.setattr(M.MitsubaGonioreflectometer, "render_view", real)
    assert not out.exists()
    kept = sorted(p.name for p in M.partial_path(out).iterdir())
    assert kept == ["partial.json", "view-00000.npy", "view-00001.npy", "view-00002.npy"]

    with pytest.raises(BtfquiltError, match=r"left 3 of 6 views.*--resume.*--force"):
        M.render_mitsuba(out, views, views, **kw)
    other = {**kw, "settings": M.RenderSettings(spp=3)}
    with pytest.raises(BtfquiltError, match=r"other settings \(spp was 2, now 3\)"):
        M.render_mitsuba(out, views, views, resume=True, **other)

    done = M.render_mitsuba(out, views, views, resume=True, **kw)
    assert (done["rendered_views"], done["resumed_views"]) == (3, 3)
    assert not M.partial_path(out).exists()
    a, b = open_btf(out), open_btf(tmp_path / "whole.btf.zarr")
    np.testing.assert_array_equal(a.read(), b.read())
    assert a.provenance["spp"] == 2 and a.provenance["variant"] == "scalar_rgb"


def test_ctrl_c_keeps_finished_views_and_resume_continues(tmp_path):
    out = tmp_path / "w.btf.zarr"
    with OnTerminal(_cmd(out)) as p:
        p.wait_for(*bar_count("mitsuba", 9))  # into the second view: the first is kept
        p.send_signal(signal.SIGINT)
        code, err = p.finish()
    assert code == 130, err
    assert "--resume continues" in err and "Traceback" not in err
    assert not out.exists() and M.partial_path(out).is_dir()
    r = subprocess.run([*_cmd(out, "--resume", "--json")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["resumed_views"] >= 1 and summary["rendered_views"] < 8
    assert out.is_dir() and not M.partial_path(out).exists()


def _scene(tmp_path: Path, body: str, name: str = "s.xml") -> Path:
    f = tmp_path / name
    f.write_text(f'<scene version="3.0.0">{body}</scene>')
    return f


PATCH = """<shape type="rectangle"><transform name="to_world"><scale x="2" y="2"/></transform>
<bsdf type="diffuse"><rgb name="reflectance" value="1"/></bsdf></shape>"""


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("<scene", r"not well-formed XML \(line 1\)"),
        ("<shape/>", r"expected a Mitsuba 3 scene \(a <scene> root\), got <shape>"),
        (
            '<scene version="3.0.0"><emitter type="constant"/></scene>',
            r"has an <emitter>; btfquilt adds the light itself",
        ),
        (
            '<scene version="3.0.0"><sensor type="perspective"/></scene>',
            r"has an <sensor>; btfquilt adds the sensor itself",
        ),
        (
            '<scene version="3.0.0"><shape type="no-such-plugin"/></scene>',
            r"does not load as a Mitsuba 3 scene",
        ),
        (
            '<scene version="3.0.0"><shape type="rectangle"><bsdf type="diffuse"/>'
            '<emitter type="area"/></shape></scene>',
            r"has an emitting shape",
        ),
        (
            '<scene version="3.0.0"><shape type="rectangle"/></scene>',
            r"span x -1 to 1.*the patch is the square \[-1, 1\]\^2",
        ),
    ],
)
def test_a_scene_that_breaks_the_conventions_is_refused_in_our_words(
    tmp_path, scalar, text, message
):
    f = tmp_path / "bad.xml"
    f.write_text(text)
    if "span x" in message:  # exactly the patch is fine; shrink it below
        f.write_text(
            text.replace(
                'type="rectangle"/>',
                'type="rectangle">'
                '<transform name="to_world"><scale x="0.5" y="0.5"/></transform></shape>',
            )
        )
        message = r"span x -0.5 to 0.5.*the patch is the square \[-1, 1\]\^2"
    with pytest.raises(BtfquiltError, match=message) as e:
        M.scene_from_file(scalar, f, 8)
    text = str(e.value)
    assert text.startswith(str(f)) and "\n" not in text and "parser.cpp" not in text, text


def test_a_bad_scene_on_the_command_line_is_one_line_and_leaves_nothing(tmp_path):
    f = _scene(tmp_path, '<shape type="no-such-plugin"/>')
    out = tmp_path / "o.btf.zarr"
    cmd = [sys.executable, "-m", "btfquilt", "sample", "--renderer", "mitsuba", "--variant",
           "scalar_rgb", "--scene", str(f), "--size", "8", "--directions", "uniform-2",
           "-o", str(out)]  # fmt: skip
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(f) in lines[0] and "does not load" in lines[0], r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.xml"]


def test_a_users_scene_renders_with_the_store_convention(tmp_path, scalar):
    f = _scene(tmp_path, PATCH)
    views = DirectionSet.from_degrees("t", [0, 60], [0, 90])
    out = tmp_path / "u.btf.zarr"
    s = M.render_mitsuba(
        out, views, views, scene_file=f, size=8, settings=M.RenderSettings(spp=1),
        variant="scalar_rgb",
    )  # fmt: skip
    from btfquilt.btf import open_btf

    btf = open_btf(out)
    assert s["variant"] == "scalar_rgb" and btf.provenance["scene"] == "s.xml"
    np.testing.assert_allclose(btf.read().mean(axis=(0, 2, 3, 4)), np.cos(views.theta) / math.pi,
                               rtol=2e-3)  # fmt: skip


def test_options_of_one_renderer_are_refused_with_the_other(tmp_path, capsys):
    from btfquilt.cli import main

    base = ["sample", "--size", "8", "-o", str(tmp_path / "o.btf.zarr")]
    for extra, message in (
        (["--spp", "4"], "--spp: only with --renderer mitsuba"),
        (["--resume"], "--resume: only with --renderer mitsuba"),
        (["--renderer", "mitsuba", "--scene", "x.xml", "--material", "weave"], "not both"),
        (["--renderer", "mitsuba", "--supersample", "3"], "--supersample: only with the builtin"),
    ):
        assert main([*base, *extra]) == 2, extra
        assert message in capsys.readouterr().err, extra
    assert list(tmp_path.iterdir()) == []
