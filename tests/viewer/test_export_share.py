"""An export you can share: `export --html` without the dense sample unless asked, saying its
size and how to serve it, and a clear message when opened from disk; `export --single-file`,
one page that opens from disk near the bundle's size; `view`, whose dense sample is built only
when the page asks for it."""

from __future__ import annotations

import base64
import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from interrupt import interruptible
from tolerances import DERIVED_TEXTURE_SHARE, GOLDEN_MEAN, GOLDEN_P99

from btfquilt.btf import store_bytes
from btfquilt.cli import main
from btfquilt.render.material import REALTIME_COMPONENTS, RenderMaterial

from .kit import VIEWPORT, open_page, wait_until

#: The largest single-file page, in bytes per byte of the bundle (issue 19: "about 1.5x").
SINGLE_FILE_PER_BUNDLE_BYTE = 1.5


def run(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def dense_files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob("dense*"))


@pytest.fixture(scope="module")
def recorded(material, tmp_path_factory) -> Path:
    """The test bundle as `compress` writes it: recording its input store."""
    from btfquilt.compress import save_bundle

    model = dataclasses.replace(material.model, provenance={"input": str(material.dense)})
    return save_bundle(model, tmp_path_factory.mktemp("recorded") / "beetle.btfc")


def test_export_html_leaves_the_dense_sample_out_and_says_how_to_serve_it(
    material, recorded, tmp_path, capsys
):
    out = tmp_path / "site"
    code, text, err = run(capsys, "export", "--html", out, recorded, "--qmap", material.qmap_path)
    assert code == 0, err
    assert dense_files(out) == []
    doc = json.loads((out / "package/material.json").read_text())
    assert "dense" not in doc["variants"] and "--dense" in doc["info"]["dense"]["unavailable"]
    size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    m = re.search(r"^size: ([0-9.]+) (KiB|MiB)$", text, re.M)
    assert m, text
    unit = 1024 ** ("KiB", "MiB").index(m[2]) * 1024
    assert float(m[1]) * unit == pytest.approx(size, abs=0.05 * unit)  # one decimal shown
    assert f"python3 -m http.server -d {out} 8000" in text and "http://localhost:8000/" in text


def test_export_html_with_dense_holds_the_dense_sample(material, recorded, tmp_path, capsys):
    qmap = ["--qmap", material.qmap_path]
    for args, source in (
        (["--dense", material.dense], "file"),  # a store
        (["--dense"], "bundle"),  # the bundle's recorded input
    ):
        out = tmp_path / f"site-{source}"
        code, _, err = run(capsys, "export", "--html", out, recorded, *qmap, *args, "--json")
        assert code == 0, err
        assert dense_files(out) == ["dense-u_dense.bin", "dense.json"]
        doc = json.loads((out / "package/material.json").read_text())
        assert doc["variants"]["dense"]["file"] == "dense.json"
        assert doc["info"]["dense"] == {"source": source, "path": "beetle.btf.zarr"}
    # Asked for without a store, from a bundle that records none: an error, nothing written.
    code, _, err = run(capsys, "export", "--html", tmp_path / "x", material.bundle, "--dense")
    assert code == 2 and "records no input store" in err and "--dense STORE" in err
    assert not (tmp_path / "x").exists()


def test_an_html_export_opened_from_disk_says_to_serve_it(material, browser, tmp_path, capsys):
    """Chromium as a user has it (no --allow-file-access-from-files): the page says what to do
    instead of showing an empty canvas."""
    out = tmp_path / "my site"
    assert run(capsys, "export", "--html", out, material.bundle)[0] == 0
    ctx = browser.new_context(viewport=VIEWPORT)
    try:
        page = ctx.new_page()
        page.goto((out / "index.html").as_uri())
        page.wait_for_selector("#error", state="visible", timeout=10_000)
        text = page.text_content("#error")
        assert "opened from disk" in text and "web server" in text
        assert f"python3 -m http.server -d '{out}' 8000" in text
        assert "export --single-file" in text
    finally:
        ctx.close()


@pytest.fixture(scope="module")
def single_file(material, tmp_path_factory) -> tuple[Path, dict]:
    from btfquilt.viewer.export import export_single_file

    out = tmp_path_factory.mktemp("single") / "beetle.html"
    return out, export_single_file(out, material.bundle, qmap=material.qmap_path)


def test_a_single_file_page_is_at_most_one_and_a_half_bundles(material, single_file):
    out, summary = single_file
    bundle = store_bytes(material.bundle)
    assert summary["bytes"] == out.stat().st_size and summary["bundle_bytes"] == bundle
    assert out.stat().st_size <= SINGLE_FILE_PER_BUNDLE_BYTE * bundle, (out.stat().st_size, bundle)
    text = out.read_text()
    assert 'src="' not in text and "modulepreload" not in text  # nothing to fetch
    assert summary["mesh"] == "plane" and summary["derived_textures"] == 3


def test_a_single_file_page_renders_from_disk_as_the_served_page(browser, viewer, single_file):
    out, _ = single_file
    page = open_page(browser, out.as_uri())
    try:
        frame = page.pixels()
        assert frame.std() > 5, "a blank frame"
        state = {k: v for k, v in page.state().items() if k not in ("size", "autoScale")}
        viewer.state(**state)
        d = np.abs(frame.astype(np.int16) - viewer.pixels().astype(np.int16))
        assert d.mean() <= GOLDEN_MEAN and np.percentile(d, 99) <= GOLDEN_P99
        assert page.page.is_disabled("#dense-sample")  # no dense sample in a single file
        assert page.errors() == [], page.messages
    finally:
        page.page.context.close()


def derived(page, name: str) -> np.ndarray:
    data = page.page.evaluate(
        """async n => {
            const b = await window.btfquiltSingleFile.derive(n);
            let s = "";
            for (let i = 0; i < b.length; i += 0x8000)
                s += String.fromCharCode(...b.subarray(i, i + 0x8000));
            return btoa(s);
        }""",
        name,
    )
    return np.frombuffer(base64.b64decode(data), np.uint8)


def same_but_ties(got: np.ndarray, want: np.ndarray, unit: str) -> None:
    """Equal but for values on a rounding tie: one step apart (bytes, or half floats)."""
    assert got.size == want.size
    g, w = got.view(unit).astype(np.int32), want.view(unit).astype(np.int32)
    assert np.abs(g - w).max(initial=0) <= 1
    assert np.count_nonzero(g != w) <= DERIVED_TEXTURE_SHARE * g.size


@pytest.mark.parametrize("preset", ["balanced", "paper"])
def test_the_single_file_page_derives_the_textures_the_renderer_uploads(
    material, models, browser, tmp_path, preset
):
    """The texel-PCA form's light table and both forms' mip levels, made on the page from
    what the file holds, against RenderMaterial's."""
    from btfquilt.compress import save_bundle
    from btfquilt.viewer.export import export_single_file

    model = models[preset]
    bundle = save_bundle(model, tmp_path / f"{preset}.btfc")
    out = tmp_path / f"{preset}.html"
    summary = export_single_file(out, bundle, qmap=material.qmap_path, any_sample=True)
    assert out.stat().st_size <= SINGLE_FILE_PER_BUNDLE_BYTE * store_bytes(bundle)
    mat = RenderMaterial.build(model, material.qmap, components=REALTIME_COMPONENTS)
    raw = RenderMaterial.build(model, None, components=REALTIME_COMPONENTS)
    want = {"package/u_mips.bin": mat.textures["u_mips"],
            "package/raw-u_mips.bin": raw.textures["u_mips"]}  # fmt: skip
    if mat.pca:
        want["package/u_light_table.bin"] = mat.textures["u_light_table"]
    assert summary["derived_textures"] == len(want)
    page = open_page(browser, out.as_uri(), wait=False)
    try:
        wait_until(page.page, "window.btfquiltSingleFile !== undefined")
        for name, t in want.items():
            unit = "<u2" if t.format == "rgba16f" else "u1"
            same_but_ties(derived(page, name), np.frombuffer(t.levels[0].tobytes(), np.uint8), unit)
    finally:
        page.page.context.close()


def test_export_single_file_is_refused_over_what_it_did_not_write(material, single_file, capsys):
    out, _ = single_file
    base = ["export", material.bundle, "--qmap", material.qmap_path]
    code, _, err = run(capsys, *base, "--single-file", out)
    assert code == 2 and "already exists" in err
    assert run(capsys, *base, "--single-file", out, "--force")[0] == 0  # its own page
    other = out.with_name("notes.html")
    other.write_text("<!doctype html><p>mine</p>")
    code, _, err = run(capsys, *base, "--single-file", other, "--force")
    assert code == 2 and "not a btfquilt single-file page" in err
    assert other.read_text() == "<!doctype html><p>mine</p>"
    for argv, words in (
        ([*base, "--single-file", material.qmap_path, "--force"], "--single-file"),  # an input
        ([*base, "--single-file", material.bundle / "p.html"], "--single-file"),  # inside one
        ([*base, "--single-file", out.with_name("d.html"), "--dense"], "no dense sample"),
    ):  # fmt: skip
        code, _, err = run(capsys, *argv)
        assert code == 2 and words in err, (argv, err)
    with pytest.raises(SystemExit):  # one or the other
        main([str(a) for a in [*base, "--single-file", out.with_name("e.html"), "--html", "s"]])
    assert "not allowed with" in capsys.readouterr().err
    assert not out.with_name("d.html").exists() and not out.with_name("e.html").exists()


def test_view_builds_the_dense_sample_only_when_the_page_asks(material, browser, tmp_path):
    from btfquilt.viewer.site import dense_upload_bytes

    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "DISPLAY": "", "TMPDIR": str(tmp)}
    cmd = [sys.executable, "-m", "btfquilt", "view", str(material.bundle), "--qmap",
           str(material.qmap_path), "--dense", str(material.dense), "--no-browser"]  # fmt: skip
    pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True, "env": env}
    with interruptible(cmd, **pipes) as proc:
        line = proc.stdout.readline()
        m = re.search(r"http://127\.0\.0\.1:\d+/", line)
        assert m, (line, proc.stderr.read() if proc.poll() is not None else "")
        (folder,) = tmp.iterdir()
        assert dense_files(folder) == []  # right after the URL line
        with urllib.request.urlopen(m[0] + "package/material.json", timeout=30) as r:
            doc = json.loads(r.read())  # answered once the package is written
        assert dense_files(folder) == [] and doc["variants"]["dense"]["file"] == "dense.json"
        dense = RenderMaterial.dense(material.btf, material.qmap)
        assert doc["variants"]["dense"]["info"]["gpu_bytes_total"] == dense.info["gpu_bytes_total"]
        mat = RenderMaterial.build(material.model, material.qmap, components=REALTIME_COMPONENTS)
        assert dense_upload_bytes(material.btf, mat) == dense.info["gpu_bytes_total"]
        page = open_page(browser, m[0])
        try:
            assert dense_files(folder) == []
            page.state(dense=True)  # the toggle: the server builds the dense sample now
            assert page.page.text_content("#info-shown") == "dense sample (uncompressed)"
            assert page.pixels().std() > 5 and page.errors() == [], page.messages
        finally:
            page.page.context.close()
        assert dense_files(folder) == ["dense-u_dense.bin", "dense.json"]
        atlas = (folder / "dense-u_dense.bin").read_bytes()
        assert atlas == np.ascontiguousarray(dense.textures["u_dense"].levels[0]).tobytes()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 0, proc.stderr.read()
    assert list(tmp.iterdir()) == []
