"""Hostile inputs (issue 17): every one ends in one line naming the file and what is wrong, at
once, with nothing written; none hangs, exhausts memory or prints a traceback.

The command line runs in this process (``btfquilt.cli.main``) where nothing can hang; FIFOs,
devices and zip bombs run in a child process under a time limit and a memory limit.
"""

from __future__ import annotations

import errno
import hashlib
import io
import json
import os
import resource
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from btfquilt.cli import main
from btfquilt.errors import BtfquiltError

#: A child's limits: seconds, and bytes of address space.
CHILD_SECONDS = 60
CHILD_MEMORY = 3 * 2**30
#: The largest file a child may write.
CHILD_FILE = 256 * 2**20


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """``btfquilt ARGV`` in this process: (exit status, stderr)."""
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as e:  # argparse
        rc = int(e.code or 0)
    return rc, capsys.readouterr().err


def one_line(err: str, command: str) -> str:
    """The error line of a failed command, checked to be the only one besides argparse's
    usage, and no traceback."""
    assert "Traceback" not in err and "Exception ignored" not in err, err
    lines = [s for s in err.splitlines() if s.strip()]
    errors = [s for s in lines if s.startswith(f"btfquilt {command}: error: ")]
    assert len(errors) == 1 and lines[-1] == errors[0], err
    assert all(s.startswith(("usage:", " ")) for s in lines[:-1]), err
    return errors[0]


def refused(argv: list[str], capsys: pytest.CaptureFixture[str], *words: str) -> str:
    """Run ``argv``, which must fail with exit 2 and one line holding ``words``."""
    rc, err = run(argv, capsys)
    line = one_line(err, argv[0])
    assert rc == 2, err
    for w in words:
        assert w in line, line
    return line


def listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


_CHILD = """
import contextlib, io, json, sys
from btfquilt.cli import main
out = []
for argv in json.loads(sys.argv[1]):
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as e:
            rc = int(e.code or 0)
    out.append([rc, err.getvalue()])
print(json.dumps(out))
"""


def _limits() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (CHILD_MEMORY, CHILD_MEMORY))
    resource.setrlimit(resource.RLIMIT_FSIZE, (CHILD_FILE, CHILD_FILE))


def run_isolated(cases: list[list[str]], cwd: Path) -> list[tuple[int, str]]:
    """Each ``btfquilt ARGV`` of ``cases`` in one child process, under :data:`CHILD_SECONDS`
    and :data:`CHILD_MEMORY`: [(exit status, stderr)]."""
    argvs = json.dumps([[str(a) for a in c] for c in cases])
    t = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, argvs],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=CHILD_SECONDS,
        preexec_fn=_limits,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert time.perf_counter() - t < CHILD_SECONDS
    return [(rc, err) for rc, err in json.loads(proc.stdout)]


# -- inputs, made once -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def kit(pebbles16_paper, tmp_path_factory):
    """A tiny store, two bundles of it (one per light order: two materials of one size), a map
    of the first, and a small image: ``kit / NAME``."""
    import shutil

    from btfquilt._png import save_png

    d = tmp_path_factory.mktemp("hostile")
    for name in ("S.btf.zarr", "v.btfc"):
        shutil.copytree(pebbles16_paper / name, d / name)
    cases = [
        ["compress", d / "S.btf.zarr", "-o", d / "other.btfc", "--preset", "paper",
         "--light-order", "3", "--no-holdout"],
        ["synthesize", d / "v.btfc", "--size", "32", "--patch", "8", "-o", d / "m.qmap.npz"],
    ]  # fmt: skip
    for argv in cases:
        assert main([str(a) for a in argv] + ["--json"]) == 0, argv
    rng = np.random.default_rng(0)
    save_png(rng.integers(0, 256, (32, 32, 3), dtype=np.uint8), d / "img.png")
    return d


@pytest.fixture
def copy_of(kit, tmp_path):
    """A fresh copy of a kit member in this test's folder."""
    import shutil

    def copy(name: str) -> Path:
        src = kit / name
        dst = tmp_path / name
        if src.is_dir():
            shutil.copytree(src, dst)
        else:
            shutil.copy(src, dst)
        return dst

    return copy


def _map_zip(path: Path, meta: object, **arrays: np.ndarray) -> Path:
    """A map file written as np.savez would, with ``meta`` (JSON) and ``arrays`` replaced."""
    members = {
        "indices": np.zeros((4, 4, 2), np.uint16),
        "patch_ids": np.zeros((4, 4), np.uint32),
        **arrays,
    }
    with open(path, "wb") as f:
        np.savez(f, meta=np.array(json.dumps(meta)), **members)
    return path


GOOD_META = {"format": "qmap", "version": 1, "sample_shape": [16, 16], "sample_hash": ""}


# -- 1. the Quilting Map's sample is checked against the bundle ---------------------------------


def test_render_refuses_a_map_of_another_material(kit, tmp_path, capsys):
    png = tmp_path / "r.png"
    argv = ["render", kit / "other.btfc", "--qmap", kit / "m.qmap.npz", "-o", png,
            "--size", "16x16", "--mesh", "plane"]  # fmt: skip
    line = refused(argv, capsys, str(kit / "m.qmap.npz"), "sample_hash", "--any-sample")
    assert "other.btfc" in line and not png.exists()
    assert run([*argv, "--any-sample"], capsys)[0] == 0 and png.is_file()
    # The map of this very material passes without it.
    png2 = tmp_path / "r2.png"
    argv = ["render", kit / "v.btfc", "--qmap", kit / "m.qmap.npz", "-o", png2, "--size", "16x16"]
    assert run([*argv, "--mesh", "plane"], capsys)[0] == 0 and png2.is_file()


def test_export_and_view_refuse_a_map_of_another_material(kit, tmp_path, capsys):
    from btfquilt.viewer.site import load_inputs

    html = tmp_path / "site"
    argv = ["export", kit / "other.btfc", "--qmap", kit / "m.qmap.npz", "--html", html]
    refused(argv, capsys, "sample_hash", "--any-sample")
    assert listing(tmp_path) == []
    assert run([*argv, "--any-sample"], capsys)[0] == 0 and (html / "index.html").is_file()
    view = ["view", kit / "other.btfc", "--qmap", kit / "m.qmap.npz", "--no-browser"]
    refused(view, capsys, "sample_hash", "--any-sample")
    # --any-sample would serve: its loading is what view runs first.
    inputs = load_inputs(kit / "other.btfc", kit / "m.qmap.npz", any_sample=True)
    assert inputs.qmap_source == "file"


def test_a_map_without_a_sample_hash_is_refused_unless_any_sample(kit, tmp_path, capsys):
    qmap = _map_zip(
        tmp_path / "bare.qmap.npz", {k: v for k, v in GOOD_META.items() if k != "sample_hash"}
    )
    argv = ["export", kit / "v.btfc", "--qmap", qmap, "--html", tmp_path / "site"]
    refused(argv, capsys, "sample_hash")
    assert run([*argv, "--any-sample"], capsys)[0] == 0


# -- 2. Quilting Map files read with import's limits --------------------------------------------


def _stored(name: str, data: bytes) -> tuple[str, bytes, int, int, int]:
    return (name, data, 0, zlib.crc32(data), len(data))


def _raw_zip(path: Path, members: list[tuple[str, bytes, int, int, int]]) -> Path:
    """A zip written by hand: (name, stored bytes, method, crc, declared size) per member, so
    that a member can declare what it likes."""
    out, central = bytearray(), bytearray()
    for name, stored, method, crc, size in members:
        n = name.encode()
        offset = len(out)
        out += struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, method, 0, 0x21, crc,
                           len(stored), size, len(n), 0) + n + stored  # fmt: skip
        central += struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 20, 20, 0, method, 0, 0x21,
                               crc, len(stored), size, len(n), 0, 0, 0, 0, 0o100644 << 16,
                               offset) + n  # fmt: skip
    end = struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, len(members), len(members), len(central),
                      len(out), 0)  # fmt: skip
    path.write_bytes(bytes(out + central + end))
    return path


def _rest() -> list[tuple[str, bytes, int, int, int]]:
    """Good patch_ids and meta members, stored as np.savez stores them."""
    members = []
    for name, a in (("patch_ids", np.zeros((4, 4), np.uint32)),
                    ("meta", np.array(json.dumps(GOOD_META)))):  # fmt: skip
        buf = io.BytesIO()
        np.lib.format.write_array(buf, a)
        members.append(_stored(f"{name}.npy", buf.getvalue()))
    return members


def _huge_shape(path: Path) -> Path:
    """A map whose indices header declares 16 GiB of data, and holds 64 bytes."""
    header = b"{'descr': '<u2', 'fortran_order': False, 'shape': (65536, 65536, 2), }"
    member = _npy_header(header + b" " * 40 + b"\n") + b"\0" * 64
    return _raw_zip(path, [*_rest(), _stored("indices.npy", member)])


def _bomb(path: Path, mebibytes: int) -> Path:
    """A map whose indices member inflates to ``mebibytes`` MiB of zeros from about a
    thousandth of that (deflate blocks of 1 MiB of zeros, repeated)."""
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    block = c.compress(b"\0" * 2**20) + c.flush(zlib.Z_FULL_FLUSH)
    data = block * mebibytes + b"\x03\x00"  # then an empty final block
    return _raw_zip(path, [*_rest(), ("indices.npy", data, 8, 0, mebibytes * 2**20)])


def test_a_zip_bomb_map_is_refused_at_once(kit, tmp_path):
    big = _bomb(tmp_path / "big.qmap.npz", 3800)  # 3.7 GiB from 3.8 MB
    dense = _bomb(tmp_path / "dense.qmap.npz", 600)  # 600 MiB, 1000-fold
    huge = _huge_shape(tmp_path / "huge.qmap.npz")
    assert big.stat().st_size < 8 * 2**20
    maps = [big, dense, huge]
    t = time.perf_counter()
    results = run_isolated(
        [["export", kit / "v.btfc", "--qmap", m, "--html", tmp_path / f"site-{m.stem}"]
         for m in maps],
        tmp_path,
    )  # fmt: skip
    assert time.perf_counter() - t < 20
    for (rc, err), words in zip(
        results,
        [["indices", "members over"], ["indices", "zip bomb"],
         ["indices", "declares 17179869184 bytes"]],
        strict=True,
    ):  # fmt: skip
        line = one_line(err, "export")
        assert rc == 2 and all(w in line for w in words), line
    assert listing(tmp_path) == sorted(m.name for m in maps)


def _npy_file(path: Path) -> None:
    """A plain .npy file (np.save adds no suffix to an open file)."""
    with open(path, "wb") as f:
        np.save(f, np.zeros((4, 4, 2), np.uint16))


def _link_member(path: Path) -> None:
    """A map whose indices member is a symbolic link (as zip records one)."""
    import zipfile

    with zipfile.ZipFile(path, "w") as z:
        for name, data, *_ in _rest():
            z.writestr(name, data)
        info = zipfile.ZipInfo("indices.npy")
        info.external_attr = 0o120777 << 16
        z.writestr(info, "/dev/zero")


def _npy_header(header: bytes, version: int = 1) -> bytes:
    if version == 1:
        return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header
    return b"\x93NUMPY\x02\x00" + struct.pack("<I", len(header)) + header


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda p: p.write_bytes(b""), ["empty file"]),
        (_npy_file, [".npy"]),
        (_link_member, ["indices", "not a file"]),
        (lambda p: p.write_bytes(b"PK\x03\x04 not really"), ["not a Quilting Map"]),
        (
            lambda p: _raw_zip(p, [*_rest(), _stored("indices.npy", _npy_header(b"{" * 60000))]),
            ["indices", "array header of 60000 bytes"],
        ),
        (
            lambda p: _raw_zip(
                p, [*_rest(), _stored("indices.npy", b"\x93NUMPY\x02\x00\xff\xff\xff\xff")]
            ),
            ["indices", "array header of 4294967295 bytes"],
        ),
        (
            lambda p: _raw_zip(
                p, [*_rest(), _stored("indices.npy", _npy_header(b"garbage(\n" * 10))]
            ),
            ["indices", "unreadable array"],
        ),
        (
            lambda p: _map_zip(p, {k: v for k, v in GOOD_META.items() if k != "sample_shape"}),
            ["meta.sample_shape", "missing"],
        ),
        (lambda p: _map_zip(p, {**GOOD_META, "sample_shape": "big"}), ["meta.sample_shape"]),
        (lambda p: p.write_text("[" * 10), ["not a Quilting Map"]),
        (
            lambda p: _map_zip(p, GOOD_META, indices=np.zeros((4, 4, 2), np.float64)),
            ["indices", "expected a 3-D array"],
        ),
        (
            lambda p: _map_zip(p, GOOD_META, patch_ids=np.zeros((4, 4), object)),
            ["patch_ids"],
        ),
    ],
    ids=[
        "empty",
        "npy",
        "link-member",
        "bad-zip",
        "huge-header",
        "huge-header-v2",
        "garbage-header",
        "no-sample-shape",
        "bad-sample-shape",
        "text",
        "float-indices",
        "object-ids",
    ],
)
def test_bad_map_files_are_one_line_naming_file_and_field(kit, tmp_path, capsys, make, words):
    qmap = tmp_path / "bad.qmap.npz"
    make(qmap)
    line = refused(
        ["export", kit / "v.btfc", "--qmap", qmap, "--html", tmp_path / "site"], capsys, *words
    )
    assert str(qmap) in line and not (tmp_path / "site").exists()


def test_deeply_nested_map_metadata_is_an_error(kit, tmp_path, capsys):
    qmap = tmp_path / "deep.qmap.npz"
    with open(qmap, "wb") as f:
        np.savez(f, indices=np.zeros((4, 4, 2), np.uint16), patch_ids=np.zeros((4, 4), np.uint32),
                 meta=np.array("[" * 100000 + "]" * 100000))  # fmt: skip
    refused(["export", kit / "v.btfc", "--qmap", qmap, "--html", tmp_path / "s"], capsys, "meta")


# -- FIFOs, devices, links: refused before they are opened ---------------------------------------


def test_maps_and_bundle_members_that_are_no_regular_files_are_refused(kit, tmp_path):
    import shutil

    fifo_map = tmp_path / "fifo.qmap.npz"
    os.mkfifo(fifo_map)
    zero_map = tmp_path / "zero.qmap.npz"
    zero_map.symlink_to("/dev/zero")
    bundles = {}
    for case in ("fifo-member", "zero-member", "link-member", "fifo-manifest", "dir-member"):
        b = tmp_path / f"{case}.btfc"
        shutil.copytree(kit / "v.btfc", b)
        member = b / ("manifest.json" if case == "fifo-manifest" else "coefficients.bin")
        if case == "link-member":  # a link to a copy of the very same bytes
            shutil.copy(member, tmp_path / "elsewhere.bin")
        member.unlink()
        if case.startswith("fifo"):
            os.mkfifo(member)
        elif case == "zero-member":
            member.symlink_to("/dev/zero")
        elif case == "link-member":
            member.symlink_to(tmp_path / "elsewhere.bin")
        else:
            member.mkdir()
        bundles[case] = b
    cases = [["export", kit / "v.btfc", "--qmap", m, "--html", tmp_path / "site"]
             for m in (fifo_map, zero_map)]  # fmt: skip
    cases += [["render", b, "-o", tmp_path / f"{name}.png"] for name, b in bundles.items()]
    results = run_isolated(cases, tmp_path)
    for (rc, err), argv in zip(results, cases, strict=True):
        line = one_line(err, argv[0])
        assert rc == 2, err
        assert any(w in line for w in ("not a regular file", "symbolic link", "a folder")), line
    assert "coefficients.bin" in results[2][1] and "manifest.json" in results[5][1]
    assert not (tmp_path / "site").exists() and not list(tmp_path.glob("*.png"))


# -- 3. bundles: sizes against the manifest, fields named right, nesting -----------------------


def _manifest(bundle: Path) -> dict:
    return json.loads((bundle / "manifest.json").read_text())


def test_nan_in_coefficient_scale_is_named_as_such(copy_of, tmp_path, capsys):
    b = copy_of("v.btfc")
    f = b / "coefficient_scale.bin"
    a = np.fromfile(f, "<f4")
    a[0] = np.nan
    a.tofile(f)
    man = _manifest(b)
    man["arrays"]["coefficient_scale"]["sha256"] = hashlib.sha256(f.read_bytes()).hexdigest()
    (b / "manifest.json").write_text(json.dumps(man))
    line = refused(["render", b, "-o", tmp_path / "x.png"], capsys, "arrays.coefficient_scale")
    assert "coefficient_offset" not in line


def test_a_wrong_byte_length_says_what_is_wrong(copy_of, tmp_path, capsys):
    b = copy_of("v.btfc")
    man = _manifest(b)
    expected = man["arrays"]["coefficients"]["byte_length"]
    man["arrays"]["coefficients"]["byte_length"] = -1
    (b / "manifest.json").write_text(json.dumps(man))
    line = refused(["render", b, "-o", tmp_path / "x.png"], capsys, "byte_length", "-1")
    assert f"expected {expected}" in line and "the file has" not in line


def test_a_member_of_the_wrong_size_is_refused_before_it_is_read(copy_of, tmp_path, capsys):
    b = copy_of("v.btfc")
    with open(b / "coefficients.bin", "ab") as f:
        f.write(b"\0" * 4096)
    refused(["render", b, "-o", tmp_path / "x.png"], capsys, "coefficients.bin", "the file has")


def test_a_deeply_nested_manifest_is_one_line(copy_of, tmp_path, capsys):
    b = copy_of("v.btfc")
    (b / "manifest.json").write_text("[" * 100000 + "]" * 100000)
    refused(["render", b, "-o", tmp_path / "x.png"], capsys, "manifest.json", "nested")
    refused(["synthesize", b, "-o", tmp_path / "m.qmap.npz"], capsys, "manifest.json")


def test_a_huge_direction_table_in_a_manifest_is_refused(copy_of, tmp_path, capsys):
    b = copy_of("v.btfc")
    man = _manifest(b)
    from btfquilt.directions import MAX_DIRECTIONS

    n = MAX_DIRECTIONS + 1
    man["views"] = {"name": "x", "theta_deg": [10.0] * n, "phi_deg": [0.0] * n}
    (b / "manifest.json").write_text(json.dumps(man))
    refused(["render", b, "-o", tmp_path / "x.png"], capsys, "views", str(MAX_DIRECTIONS))


# -- 4. numbers: finite and in range, refused while parsing --------------------------------------


@pytest.mark.parametrize(
    ("command", "extra", "word"),
    [
        ("render", ["--exposure", "nan"], "--exposure"),
        ("render", ["--exposure", "inf"], "--exposure"),
        ("render", ["--exposure", "-1"], "--exposure"),
        ("render", ["--uv-scale", "nan"], "--uv-scale"),
        ("render", ["--uv-scale", "0"], "--uv-scale"),
        ("render", ["--light", "1e308,0,0"], "light"),
        ("render", ["--light", "nan,1,1"], "light"),
        ("render", ["--light", "1,1,1:nan"], "light"),
        ("render", ["--light", "1,1,1:1e300"], "light"),
        ("render", ["--light", "1,1,1:1,inf,1"], "light"),
        ("render", ["--camera", "orbit:nan,20,3"], "camera"),
        ("render", ["--camera", "eye=1e308,0,0"], "camera"),
        ("render", ["--camera", "orbit:0,20,1e300"], "camera"),
        ("render", ["--frames", "-1"], "--frames"),
        ("render", ["--fps", "nan"], "--fps"),
        ("render", ["--components", "-3"], "--components"),
        ("synthesize", ["--tolerance", "nan"], "--tolerance"),
        ("synthesize", ["--p", "inf"], "--p"),
        ("synthesize", ["--max-theta", "nan"], "--max-theta"),
        ("synthesize", ["--max-theta", "-10"], "--max-theta"),
        ("synthesize", ["--max-theta", "91"], "--max-theta"),
        ("synthesize", ["--seed", "-1"], "--seed"),
        ("synthesize", ["--seed", str(2**32)], "--seed"),
        ("synthesize", ["--seed", "1.5"], "--seed"),
        ("synthesize", ["--candidates", "0"], "--candidates"),
        ("synthesize", ["--patch", "1"], "--patch"),
        ("synthesize", ["--overlap", "-2"], "--overlap"),
        ("synthesize", ["--bands", "0"], "--bands"),
        ("synthesize", ["--channels", "-1"], "--channels"),
        ("quilt-image", ["--seed", "-1"], "--seed"),
        ("quilt-image", ["--tolerance", "nan"], "--tolerance"),
        ("sample", ["--seed", "-1"], "--seed"),
        ("compress", ["--seed", "-1"], "--seed"),
        ("compress", ["--regularization", "nan"], "--regularization"),
        ("compress", ["--target-ratio", "inf"], "--target-ratio"),
        ("compress", ["--tile", "0"], "--tile"),
        ("compress", ["--light-order", "0"], "--light-order"),
        ("evaluate-compression", ["--ratios", "nan,60"], "--ratios"),
        ("view", ["--port", "70000"], "--port"),
    ],
)
def test_bad_numbers_are_refused_before_anything_runs(kit, tmp_path, capsys, command, extra, word):
    inputs = {
        "render": [kit / "v.btfc", "-o", tmp_path / "x.png"],
        "synthesize": [kit / "v.btfc", "-o", tmp_path / "x.qmap.npz"],
        "quilt-image": [kit / "img.png", "-o", tmp_path / "x.png"],
        "sample": ["--size", "16", "-o", tmp_path / "x.btf.zarr"],
        "compress": [kit / "S.btf.zarr", "-o", tmp_path / "x.btfc"],
        "evaluate-compression": [kit / "S.btf.zarr", "-o", tmp_path / "x.png"],
        "view": [kit / "v.btfc", "--no-browser"],
    }[command]
    t = time.perf_counter()
    refused([command, *inputs, *extra], capsys, word)
    assert time.perf_counter() - t < 5
    assert listing(tmp_path) == []


def test_the_library_refuses_nan_too(kit):
    from btfquilt.compress import load_bundle
    from btfquilt.synth.features import btf_features
    from btfquilt.synth.quilt import quilt

    with pytest.raises(BtfquiltError, match="tolerance"):
        quilt(np.zeros((16, 16, 3), np.float32), (24, 24), 8, 2, rule="efros-freeman",
              tolerance=float("nan"))  # fmt: skip
    with pytest.raises(BtfquiltError, match="max_theta"):
        btf_features(load_bundle(kit / "v.btfc"), max_theta_deg=float("nan"))


# -- 5. direction sets -----------------------------------------------------------------------


def test_absurd_direction_counts_are_refused_at_once(tmp_path):
    # In a child: before the cap, uniform-100000000 took all the memory there was.
    names = ["uniform-100000000", "uniform-" + "9" * 5000, "uniform-0", "uniform-\u00b2"]
    cases = [["sample", "--size", "16", option, name, "-o", tmp_path / "x.btf.zarr"]
             for name in names for option in ("--directions", "--light-directions")]  # fmt: skip
    t = time.perf_counter()
    for rc, err in run_isolated(cases, tmp_path):
        assert rc == 2 and "directions" in one_line(err, "sample"), err
    assert time.perf_counter() - t < 15 and listing(tmp_path) == []


def test_direction_set_names_its_cap():
    from btfquilt.directions import MAX_DIRECTIONS, direction_set

    with pytest.raises(BtfquiltError, match=str(MAX_DIRECTIONS)):
        direction_set("uniform-100000000")
    assert len(direction_set(f"uniform-{MAX_DIRECTIONS}")) == MAX_DIRECTIONS


def test_a_deeply_nested_direction_table_is_an_error(tmp_path, capsys):
    src = tmp_path / "shots"
    src.mkdir()
    (src / "table.json").write_text("[" * 100000 + "]" * 100000)
    refused(["import", src / "table.json", "-o", tmp_path / "x.btf.zarr"], capsys, "table.json")
    assert listing(tmp_path) == ["shots"]


# -- 6. every failure is one line ----------------------------------------------------------------


@pytest.mark.parametrize("args", [["materials"], ["info", "S.btf.zarr"]])
def test_a_broken_pipe_ends_quietly(kit, args):
    read, write = os.pipe()
    os.close(read)  # the reader has gone before anything is written
    try:
        proc = subprocess.run(
            [
                sys.executable,
                "-c",
                "import sys; from btfquilt.cli import main; sys.exit(main())",
                *args,
            ],
            cwd=kit,
            stdout=write,
            stderr=subprocess.PIPE,
            text=True,
            timeout=CHILD_SECONDS,
        )
    finally:
        os.close(write)
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr == "", proc.stderr


def _enospc(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_a_full_disk_is_one_line_and_leaves_nothing(kit, tmp_path, capsys, monkeypatch):
    from PIL import Image

    def save(img, path, *args, **kwargs):  # half a file, then the disk is full
        Path(path).write_bytes(b"\x89PNG half")
        _enospc()

    monkeypatch.setattr(Image.Image, "save", save)
    out = tmp_path / "q.png"
    argv = ["quilt-image", kit / "img.png", "-o", out, "--size", "40", "--patch", "8"]
    line = refused(argv, capsys, str(out), "No space left on device")
    assert "btfquilt-" not in line  # the output's name, not the temporary one
    assert listing(tmp_path) == []


def test_a_full_disk_while_writing_a_map(kit, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(np, "savez", _enospc)
    out = tmp_path / "m.qmap.npz"
    argv = ["synthesize", kit / "v.btfc", "-o", out, "--size", "32", "--patch", "8"]
    refused(argv, capsys, str(out), "No space left on device")
    assert listing(tmp_path) == []


def test_a_read_only_folder_is_one_line(kit, tmp_path, capsys, monkeypatch):
    real_touch = Path.touch

    def touch(self, *args, **kwargs):
        if self.parent == ro:
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(self))
        return real_touch(self, *args, **kwargs)

    ro = tmp_path / "ro"
    ro.mkdir()
    monkeypatch.setattr(Path, "touch", touch)
    argv = ["quilt-image", kit / "img.png", "-o", ro / "q.png", "--size", "40", "--patch", "8"]
    line = refused(argv, capsys, str(ro / "q.png"), "Read-only file system")
    assert "btfquilt-" not in line and listing(ro) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_folder_without_write_permission_is_one_line(kit, tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        argv = ["quilt-image", kit / "img.png", "-o", ro / "q.png", "--size", "40"]
        refused([*argv, "--patch", "8"], capsys, str(ro / "q.png"))
    finally:
        ro.chmod(0o755)


def test_a_file_given_to_demo_is_one_line(tmp_path, capsys):
    notes = tmp_path / "notes.txt"
    notes.write_text("mine")
    refused(["demo", "-o", notes, "--size", "16", "--patch", "8"], capsys, str(notes))
    assert notes.read_text() == "mine" and listing(tmp_path) == ["notes.txt"]


@pytest.mark.parametrize("address", ["nonsense", "tcp://127.0.0.1:1", "tcp://host:99999", "a:b"])
def test_a_bogus_scheduler_fails_in_seconds(kit, tmp_path, capsys, address):
    t = time.perf_counter()
    argv = ["compress", kit / "S.btf.zarr", "-o", tmp_path / "c.btfc", "--preset", "paper",
            "--no-holdout", "--scheduler", address]  # fmt: skip
    refused(argv, capsys, "--scheduler")
    assert time.perf_counter() - t < 10 and listing(tmp_path) == []


def test_a_bundle_given_to_compress_is_one_line(kit, tmp_path, capsys):
    refused(["compress", kit / "v.btfc", "-o", tmp_path / "c.btfc"], capsys, "v.btfc")
    assert listing(tmp_path) == []


# -- 7. the demo's options are checked before anything is written ------------------------------


@pytest.mark.parametrize(
    "extra",
    [
        ["--frames", "-1"],
        ["--frames", "0"],
        ["--size", "3"],
        ["--size", "-5"],
        ["--patch", "1"],
        ["--output-size", "0"],
        ["--render-size", "0"],
        ["--material", "nope"],
        ["--btf", "missing.btf.zarr"],
    ],
)
def test_demo_options_are_checked_before_the_folder_is_made(tmp_path, capsys, extra):
    out = tmp_path / "demo"
    t = time.perf_counter()
    refused(["demo", "-o", out, *extra], capsys)
    assert time.perf_counter() - t < 5 and not out.exists()


def test_demo_options_check_themselves():
    from btfquilt.demo import DemoOptions

    for bad in ({"frames": -1}, {"size": 2}, {"seed": -1}, {"render_size": 10**9},
                {"material": "nope"}, {"frames": 1.5}):  # fmt: skip
        with pytest.raises(BtfquiltError):
            DemoOptions(**bad)
    DemoOptions(material="nope", btf="x.btf.zarr")  # the material is not sampled then
