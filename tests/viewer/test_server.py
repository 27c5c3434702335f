"""The viewer's server: loopback only, the served folders only, the right content types; the
render package; the `view` and `export` subcommands."""

from __future__ import annotations

import dataclasses
import http.client
import json
import os
import re
import signal
import socket
import subprocess
import sys
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from interrupt import interruptible

from btfquilt.btf import BTF
from btfquilt.cli import main
from btfquilt.directions import ubo2003, uniform_hemisphere
from btfquilt.errors import BtfquiltError
from btfquilt.render.environment import env_defines
from btfquilt.render.material import REALTIME_COMPONENTS, RenderMaterial
from btfquilt.render.mesh import builtin
from btfquilt.viewer.server import ViewerServer


def get(server, path: str, host: str | None = None, method: str = "GET"):
    """(status, headers, body) of a request sent exactly as given (no client-side cleanup)."""
    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
    try:
        conn.putrequest(method, path, skip_host=True, skip_accept_encoding=True)
        conn.putheader("Host", host or f"127.0.0.1:{server.port}")
        conn.endheaders()
        r = conn.getresponse()
        return r.status, {k.lower(): v for k, v in r.getheaders()}, r.read()
    finally:
        conn.close()


def test_it_listens_on_the_loopback_address_only(server):
    assert server.address[0] == "127.0.0.1"
    assert server.url == f"http://127.0.0.1:{server.port}/"
    for host in ("0.0.0.0", "::", "192.168.1.2", ""):
        with pytest.raises(BtfquiltError, match="loopback"):
            ViewerServer(server.httpd.roots["package"], host=host)
    # Where this machine has another address, nothing answers there.
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.connect(("192.0.2.1", 9))  # no packet is sent: this picks the outgoing interface
        own = s.getsockname()[0]
    except OSError:
        own = "127.0.0.1"
    finally:
        s.close()
    if not own.startswith("127."):
        with pytest.raises(OSError):
            socket.create_connection((own, server.port), timeout=2).close()


def test_a_port_in_use_is_a_clear_error(server):
    with pytest.raises(BtfquiltError, match=f"127.0.0.1:{server.port}"):
        ViewerServer(server.httpd.roots["package"], port=server.port)


@pytest.mark.parametrize(
    ("path", "ctype"),
    [
        ("/", "text/html; charset=utf-8"),
        ("/index.html", "text/html; charset=utf-8"),
        ("/app/main.js", "text/javascript; charset=utf-8"),
        ("/app/math.js?v=1", "text/javascript; charset=utf-8"),
        ("/app/style.css", "text/css; charset=utf-8"),
        ("/package/material.json", "application/json"),
        ("/package/u_qmap.bin", "application/octet-stream"),
        ("/package/meshes/plane.json", "application/json"),
        ("/package/meshes/plane.vertices.bin", "application/octet-stream"),
        ("/shaders/btf.frag", "text/plain; charset=utf-8"),
        ("/shaders/decode.glsl", "text/plain; charset=utf-8"),
    ],
)
def test_content_types(server, path, ctype):
    status, headers, body = get(server, path)
    assert status == 200 and headers["content-type"] == ctype and body
    assert headers["x-content-type-options"] == "nosniff"
    assert int(headers["content-length"]) == len(body)
    status, headers, body = get(server, path, method="HEAD")
    assert status == 200 and body == b"" and int(headers["content-length"]) > 0


SECRET = "top-secret-outside-the-served-folders"


@pytest.fixture
def traps(package, tmp_path):
    """A file outside the served folders, and links to it (and to its folder) inside."""
    outside = tmp_path / "secret.json"
    outside.write_text(json.dumps({"secret": SECRET}))
    links = [package / "link.json", package / "linkdir"]
    links[0].symlink_to(outside)
    links[1].symlink_to(tmp_path, target_is_directory=True)
    (package / "notes.py").write_text(SECRET)
    (package / ".hidden.json").write_text(SECRET)
    yield
    for p in (*links, package / "notes.py", package / ".hidden.json"):
        p.unlink()


@pytest.mark.parametrize(
    "path",
    [
        "/app/", "/shaders/", "/package/", "/package/meshes/", "/app", "/nothing/x.js",
        "/app/../viewer/server.py", "/app/../../render/glsl.py", "/package/../app/main.js",
        "/app/%2e%2e/server.py", "/app/%2E%2E/server.py", "/app/..%2fserver.py",
        "/app/%2e%2e%2f%2e%2e%2frender/material.py", "/shaders/..%2F..%2Fviewer/server.py",
        "/package/%252e%252e/%252e%252e/secret.json", "/package/%2e/material.json",
        "/app/..\\server.py", "/app/%5c..%5cserver.py", "//etc/passwd", "/%2fetc/passwd",
        "/package/link.json", "/package/linkdir/secret.json", "/package/notes.py",
        "/package/.hidden.json", "/package/material.json%00.png", "/app/main.js/",
        "/app/__init__.py", "/..%2f..%2f..%2fetc%2fpasswd", "/package/%ff.json",
    ],
)  # fmt: skip
def test_nothing_outside_the_served_files(server, traps, path):
    status, headers, body = get(server, path)
    assert status in (400, 404), (status, path)
    assert headers["content-type"].startswith("text/html")
    assert SECRET.encode() not in body and b"import" not in body and b"root:" not in body


def test_only_requests_to_the_loopback_name(server):
    assert get(server, "/", host=f"localhost:{server.port}")[0] == 200
    status, _, body = get(server, "/", host="attacker.example")  # DNS rebinding
    assert status == 403 and b"loopback" in body
    assert get(server, "/package/material.json", method="POST")[0] == 501


def test_an_error_page_says_what_is_wrong():
    with ViewerServer(error="bundle.btfc: not a material bundle <no manifest.json>").start() as s:
        status, headers, body = get(s, "/")
        assert status == 500 and headers["content-type"].startswith("text/html")
        text = body.decode()
        assert "not a material bundle &lt;no manifest.json&gt;" in text
        assert "cannot show the material" in text
        assert get(s, "/package/material.json")[0] == 404


def test_the_package_holds_what_the_renderer_uploads(material, package):
    doc = json.loads((package / "material.json").read_text())
    mat = RenderMaterial.build(material.model, material.qmap, components=REALTIME_COMPONENTS)
    assert doc["format"] == "btfquilt-render-package"
    assert doc["defines"] == {**mat.defines, **env_defines(mat.defines)}
    for name, t in mat.textures.items():
        spec = doc["textures"][name]
        assert (spec["format"], spec["array"], spec["filter"], spec["wrap"]) == (
            t.format, t.array, t.filter, t.wrap)  # fmt: skip
        data = (package / spec["file"]).read_bytes()
        assert spec["shape"] == list(t.levels[0].shape) and spec["byte_length"] == len(data)
        assert data == np.ascontiguousarray(t.levels[0]).tobytes()  # little-endian here
    for name, u in mat.uniforms.items():
        got = np.array(doc["uniforms"][name]["data"], np.float32).reshape(u.shape)
        np.testing.assert_array_equal(got, u)
    raw = RenderMaterial.build(material.model, None, components=REALTIME_COMPONENTS)
    variant = doc["variants"]["raw"]
    assert set(variant["textures"]) == {"u_qmap", "u_mips"} and variant["uv_scale"] == [2.0, 2.0]
    qmap = np.frombuffer((package / "raw-u_qmap.bin").read_bytes(), "<u2")
    assert np.array_equal(qmap, raw.textures["u_qmap"].levels[0].reshape(-1))
    assert doc["info"]["psnr"] == 31.25 and doc["info"]["quilting_map"]["source"] == "file"
    assert [m["name"] for m in doc["meshes"]] == ["plane", "sphere", "torus-knot"]
    spec = json.loads((package / "meshes/sphere.json").read_text())
    mesh = builtin("sphere")
    v = np.frombuffer((package / "meshes" / spec["vertices"]).read_bytes(), "<f4")
    i = np.frombuffer((package / "meshes" / spec["indices"]).read_bytes(), "<u4")
    assert np.array_equal(v.reshape(-1, 12), mesh.interleaved())
    assert np.array_equal(i, mesh.indices.reshape(-1)) and spec["stride"] == 48


def test_the_package_holds_the_dense_sample_as_the_renderer_uploads_it(material, package):
    doc = json.loads((package / "material.json").read_text())
    mat = RenderMaterial.dense(material.btf, material.qmap)
    dense = json.loads((package / "dense.json").read_text())
    assert doc["variants"]["dense"] == {"file": "dense.json", "info": dense["info"]}
    assert dense["defines"] == {**mat.defines, **env_defines(mat.defines)}
    assert dense["info"]["form"] == "dense"
    for name, t in mat.textures.items():
        spec = dense["textures"][name]
        assert (spec["format"], spec["shape"]) == (t.format, list(t.levels[0].shape))
        assert (package / spec["file"]).read_bytes() == np.ascontiguousarray(t.levels[0]).tobytes()
    for name, u in mat.uniforms.items():
        got = np.array(dense["uniforms"][name]["data"], np.float32).reshape(u.shape)
        np.testing.assert_array_equal(got, u)
    # A texture the forms share is one file; on the identity map only the map differs.
    files = {k: v["file"] for k, v in dense["textures"].items()}
    assert files["u_dense"] == "dense-u_dense.bin" and files["u_qmap"] == "u_qmap.bin"
    assert dense["raw"] == {"textures": {"u_qmap": doc["variants"]["raw"]["textures"]["u_qmap"]},
                            "uniforms": {}}  # fmt: skip
    assert doc["info"]["dense"] == {"source": "file", "path": "beetle.btf.zarr"}


@pytest.fixture(scope="module")
def other_stores(tmp_path_factory):
    """Stores that are not the test bundle's sample: 8x8 texels; 7 directions."""
    out = tmp_path_factory.mktemp("other")
    d = uniform_hemisphere(7)
    small = BTF(np.zeros((81, 81, 8, 8, 3), np.float32), ubo2003(), ubo2003())
    few = BTF(np.zeros((7, 7, 16, 16, 3), np.float32), d, d)
    return small.save(out / "small.btf.zarr"), few.save(out / "few.btf.zarr")


def test_view_and_export_refuse_a_dense_store_that_is_not_the_bundles_sample(
    material, other_stores, tmp_path, capsys
):
    small, few = other_stores
    out = tmp_path / "out"
    for store, want in (
        (small, "data: the sample is 8x8 texels, the bundle's is 16x16"),
        (few, "views: 7 directions, the bundle has 81"),
    ):
        assert (
            main(["export", "--html", str(out), str(material.bundle), "--dense", str(store)]) == 2
        )
        assert main(["view", str(material.bundle), "--no-browser", "--dense", str(store)]) == 2
        assert capsys.readouterr().err.count(f"{store}: {want}") == 2
    assert not out.exists()


def model_input(bundle):
    return json.loads((bundle / "manifest.json").read_text())["provenance"]["input"]


@pytest.mark.filterwarnings("ignore:.*holds no Quilting Map:btfquilt.errors.BtfquiltWarning")
def test_the_bundle_records_its_input_where_the_viewer_finds_it(
    material, other_stores, tmp_path, monkeypatch
):
    import btfquilt.compress.run as run
    from btfquilt.btf import open_btf
    from btfquilt.compress import preset, save_bundle
    from btfquilt.viewer.site import load_inputs

    monkeypatch.setattr(run, "compress", lambda btf, config, **kw: material.model)  # no fit
    bundle = tmp_path / "recorded.btfc"
    run.compress_to_bundle(open_btf(material.dense), preset("balanced"), bundle, holdout=False)
    inputs = load_inputs(bundle)
    assert inputs.dense is not None
    assert inputs.info["dense"] == {"source": "bundle", "path": "beetle.btf.zarr"}
    assert model_input(bundle) == str(material.dense.resolve())
    # A recorded input that is gone or does not match is no error: the page says why.
    for src, why in (
        (tmp_path / "gone.btf.zarr", "no dense sample"),
        (other_stores[0], "small.btf.zarr cannot be shown: data: the sample is 8x8"),
    ):
        model = dataclasses.replace(material.model, provenance={"input": str(src)})
        save_bundle(model, tmp_path / "b.btfc", force=True)
        inputs = load_inputs(tmp_path / "b.btfc")
        assert inputs.dense is None and why in inputs.info["dense"]["unavailable"]


def test_view_and_export_refuse_a_missing_or_invalid_bundle(tmp_path, capsys):
    bad = tmp_path / "bad.btfc"
    bad.mkdir()
    (bad / "manifest.json").write_text("{not json")
    for target in (tmp_path / "missing.btfc", bad):
        assert main(["view", str(target), "--no-browser"]) == 2
        assert main(["export", "--html", str(tmp_path / "out"), str(target)]) == 2
        err = capsys.readouterr().err
        assert "btfquilt view: error:" in err and str(target) in err
        assert "btfquilt export: error:" in err
    assert not (tmp_path / "out").exists()


def test_export_command(material, tmp_path, capsys):
    out = tmp_path / "site"
    args = ["export", "--html", str(out), str(material.bundle), "--qmap", str(material.qmap_path)]
    assert main([*args, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["output"] == str(out) and summary["quilting_map"]["size"] == [32, 32]
    assert main(args) == 2 and "already exists" in capsys.readouterr().err
    assert main([*args, "--force", "--mesh", "sphere"]) == 0
    doc = json.loads((out / "package/material.json").read_text())
    assert doc["initial_mesh"] == "sphere"
    assert sorted(p.name for p in out.iterdir()) == ["app", "index.html", "package", "shaders"]


def test_view_serves_until_ctrl_c(material, browser):
    """The command end to end: the page it serves draws (here on the identity map: the bundle
    has no Quilting Map of its own and none is given, so there is no raw-sample toggle)."""
    from .kit import open_page

    env = {**os.environ, "DISPLAY": ""}
    cmd = [sys.executable, "-m", "btfquilt", "view", str(material.bundle), "--no-browser"]
    pipes = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True, "env": env}
    with interruptible(cmd, **pipes) as proc:
        line = proc.stdout.readline()
        m = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        assert m, (line, proc.stderr.read() if proc.poll() is not None else "")
        with urllib.request.urlopen(m.group(0) + "package/material.json", timeout=10) as r:
            doc = json.loads(r.read())
        assert doc["info"]["quilting_map"]["source"] in ("identity", "bundle")
        page = open_page(browser, m.group(0))
        try:
            assert page.pixels().std() > 5 and page.errors() == [], page.messages
            if doc["info"]["quilting_map"]["source"] == "identity":
                assert page.page.is_disabled("#raw-sample")
            assert page.page.is_disabled("#dense-sample")  # the bundle records no input
        finally:
            page.page.context.close()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
        assert "stopped" in proc.stdout.read()
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", int(m.group(1))), timeout=2).close()


def test_a_mesh_file_is_offered_as_the_custom_mesh(material, tmp_path):
    import trimesh

    from btfquilt.viewer.site import load_inputs

    path = Path(tmp_path / "box.obj")
    box = trimesh.creation.box()
    box.visual = trimesh.visual.TextureVisuals(uv=np.random.default_rng(0).random((8, 2)))
    box.export(path)
    inputs = load_inputs(material.bundle, material.qmap_path, mesh=path)
    assert inputs.initial_mesh == "custom" and list(inputs.meshes)[-1] == "custom"
    assert inputs.qmap_source == "file"
    with pytest.raises(BtfquiltError, match="neither a built-in"):
        load_inputs(material.bundle, material.qmap_path, mesh="teapot")
