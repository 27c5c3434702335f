"""Nothing the user owns is destroyed: ``--force`` replaces only an output of its kind, an output
is never an input (nor inside or around one), two outputs never share a path, symbolic links
are not replaced, SIGTERM and SIGHUP clean up as Ctrl-C does, and what a killed run left is
removed by the next (issue 17)."""

import contextlib
import os
import re
import shutil
import signal
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from interrupt import OnTerminal, bar_count, dead_pid
from PIL import Image

from btfquilt import _atomic
from btfquilt.cli import main

SAMPLE = ["sample", "--material", "pebbles", "--size", "8", "--directions", "uniform-24",
          "--supersample", "1"]  # fmt: skip
COMPRESS = ["--preset", "paper", "--no-holdout"]
QUILT = ["--size", "16", "--patch", "4"]

# What check_outputs says of an output that is an input, inside one or holding one.
ABOUT_INPUT = re.compile(r"would replace the source|is inside the input|holds the input")


def cli(capsys, *args) -> tuple[int, str]:
    code = main([str(a) for a in args])
    _, err = capsys.readouterr()
    return code, err


def tree(root: Path) -> dict[str, bytes | str | None]:
    """Every path under ``root`` (and itself): a file's bytes, a link's target, None a folder."""

    def one(p: Path) -> bytes | str | None:
        if p.is_symlink():
            return "-> " + os.readlink(p)
        return None if p.is_dir() else p.read_bytes()

    out = {".": one(root)}
    if root.is_dir() and not root.is_symlink():
        out |= {str(p.relative_to(root)): one(p) for p in sorted(root.rglob("*"))}
    return out


@pytest.fixture(scope="module")
def made(pebbles8_store, tmp_path_factory):
    """A tiny store, its bundle and a small image, made once; tests work on copies."""
    d = tmp_path_factory.mktemp("outputs")
    store, bundle, image = pebbles8_store, d / "v.btfc", d / "in.png"
    assert main(["compress", str(store), "-o", str(bundle), *COMPRESS]) == 0
    rgb = np.random.default_rng(0).integers(0, 256, (12, 12, 3), dtype=np.uint8)
    Image.fromarray(rgb).save(image)
    return SimpleNamespace(store=store, bundle=bundle, image=image)


@pytest.fixture
def ins(made, tmp_path):
    """Copies of the inputs in this test's own folder."""
    shutil.copytree(made.store, tmp_path / "S.btf.zarr")
    shutil.copytree(made.bundle, tmp_path / "v.btfc")
    shutil.copy(made.image, tmp_path / "in.png")
    return SimpleNamespace(
        dir=tmp_path,
        store=tmp_path / "S.btf.zarr",
        bundle=tmp_path / "v.btfc",
        image=tmp_path / "in.png",
    )


# -- --force replaces only an output of its kind ---------------------------------------------


def _user_folder(path: Path) -> Path:
    (path / "sub").mkdir(parents=True)
    (path / "notes.txt").write_text("x\n")
    return path


@pytest.mark.parametrize(
    "command",
    [
        lambda i, d: ["preview", i.store, "-o", d],
        lambda i, d: ["quilt-image", i.image, "-o", d, *QUILT],
        lambda i, d: ["quilt-image", i.image, "-o", i.dir / "q.png", "--seams", d, *QUILT],
        lambda i, d: [*SAMPLE, "-o", d],
        lambda i, d: ["compress", i.store, "-o", d, *COMPRESS],
        lambda i, d: ["synthesize", i.bundle, "-o", d, *QUILT],
        lambda i, d: ["export", i.bundle, "--html", d],
        lambda i, d: ["render", i.bundle, "-o", d, "--size", "16x16"],
        lambda i, d: ["evaluate-compression", i.store, "-o", d, "--orders", "2", "--ratios", "4"],
    ],
    ids=[
        "preview",
        "quilt-image",
        "quilt-seams",
        "sample",
        "compress",
        "synthesize",
        "export",
        "render",
        "evaluate-compression",
    ],
)
def test_force_never_replaces_a_users_folder(ins, capsys, command):
    d = _user_folder(ins.dir / "d")
    before, inputs = tree(d), tree(ins.dir)
    code, err = cli(capsys, *command(ins, d), "--force")
    assert code == 2 and "refusing to replace it even with --force" in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert tree(d) == before
    assert tree(ins.dir) == inputs  # nothing else written either


def test_demo_force_never_replaces_a_users_folder(tmp_path, capsys):
    out = tmp_path / "demo"
    _user_folder(out / "paper.btfc")
    before = tree(tmp_path)
    small = ["--size", "16", "--patch", "8", "--output-size", "64", "--render-size", "128"]
    code, err = cli(capsys, "demo", "-o", out, *small, "--frames", "4", "--force")
    assert code == 2 and "is a folder that is not a btfquilt bundle" in err, err
    assert tree(tmp_path) == before


def test_store_and_bundle_replace_only_their_own_kind(ins, capsys):
    store, bundle, other = ins.store, ins.bundle, ins.dir / "S2.btf.zarr"
    shutil.copytree(store, other)
    kept = {p: tree(p) for p in (store, bundle, other)}
    refused = [
        [*SAMPLE, "-o", bundle],  # a store over a bundle
        ["compress", store, "-o", other, *COMPRESS],  # a bundle over a store
        ["export", bundle, "--html", store],  # a viewer over a store
        ["export", bundle, "--html", ins.dir / "S2.btf.zarr"],
    ]
    for args in refused:
        code, err = cli(capsys, *args, "--force")
        assert code == 2 and "refusing to replace it even with --force" in err, (args, err)
    notes = ins.dir / "notes.txt"
    notes.write_text("x\n")
    code, err = cli(capsys, *SAMPLE, "-o", notes, "--force")  # a store over a file
    assert code == 2 and "is a file, not a btfquilt BTF store" in err, err
    assert notes.read_text() == "x\n"
    assert {p: tree(p) for p in kept} == kept
    # Of the same kind, --force replaces.
    assert cli(capsys, *SAMPLE, "--seed", "3", "-o", store, "--force")[0] == 0
    assert tree(store) != kept[store]
    args = ["compress", store, "-o", bundle, *COMPRESS, "--light-order", "2", "--force"]
    assert cli(capsys, *args)[0] == 0
    assert tree(bundle) != kept[bundle]
    leftovers = [p.name for p in ins.dir.iterdir() if p.name.startswith(".")]
    assert leftovers == []


# -- an output is never an input, inside one or around one -------------------------------------


# An output that is the input ("is"), inside it ("in") or holding it ("holds").
ABOUT_INPUT_CASES = {
    "render-is": lambda i: ["render", i.bundle, "-o", i.bundle, "--force"],
    "render-in": lambda i: ["render", i.bundle, "-o", i.bundle / "r.png"],
    "render-holds": lambda i: ["render", i.bundle, "-o", i.dir, "--force"],
    "render-turntable-in": lambda i: (
        "render",
        i.bundle,
        "-o",
        i.dir / "r.png",
        "--turntable",
        i.bundle / "t.mp4",
    ),
    "render-dense-is": lambda i: ["render", i.bundle, "--dense", i.store, "-o", i.store, "--force"],
    "preview-is": lambda i: ["preview", i.store, "-o", i.store, "--force"],
    "preview-in": lambda i: ["preview", i.store, "-o", i.store / "p.png"],
    "preview-holds": lambda i: ["preview", i.store, "-o", i.dir, "--force"],
    "synthesize-is": lambda i: ["synthesize", i.bundle, "-o", i.bundle, "--force", *QUILT],
    "synthesize-in": lambda i: ["synthesize", i.bundle, "-o", i.bundle / "m.qmap.npz", *QUILT],
    "synthesize-into-bundle-preview-in": lambda i: (
        "synthesize",
        i.bundle,
        "--preview",
        i.bundle / "p.png",
        *QUILT,
    ),
    "synthesize-holds": lambda i: ["synthesize", i.bundle, "-o", i.dir, "--force", *QUILT],
    "export-is": lambda i: ["export", i.bundle, "--html", i.bundle, "--force"],
    "export-in": lambda i: ["export", i.bundle, "--html", i.bundle / "site"],
    "export-holds": lambda i: ["export", i.bundle, "--html", i.dir, "--force"],
    "export-dense-in": lambda i: (
        "export",
        i.bundle,
        "--dense",
        i.store,
        "--html",
        i.store / "site",
    ),
    "quilt-image-is": lambda i: ["quilt-image", i.image, "-o", i.image, "--force", *QUILT],
    "quilt-image-seams-is": lambda i: (
        "quilt-image",
        i.image,
        "-o",
        i.dir / "q.png",
        "--seams",
        i.image,
        "--force",
        *QUILT,
    ),
    "quilt-image-holds": lambda i: ["quilt-image", i.image, "-o", i.dir, "--force", *QUILT],
    "compress-is": lambda i: ["compress", i.store, "-o", i.store, "--force", *COMPRESS],
    "compress-in": lambda i: ["compress", i.store, "-o", i.store / "v.btfc", *COMPRESS],
    "evaluate-compression-in": lambda i: (
        "evaluate-compression",
        i.store,
        "-o",
        i.store / "rd.png",
    ),
    "demo-in": lambda i: ["demo", "--btf", i.store, "-o", i.store],
}


@pytest.mark.parametrize("command", ABOUT_INPUT_CASES.values(), ids=ABOUT_INPUT_CASES.keys())
def test_an_output_that_is_inside_or_holds_an_input_is_refused(ins, capsys, command):
    before = tree(ins.dir)
    code, err = cli(capsys, *command(ins))
    assert code == 2 and ABOUT_INPUT.search(err), err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert tree(ins.dir) == before


def test_an_output_through_a_link_to_an_input_is_refused(ins, capsys):
    (ins.dir / "link.btfc").symlink_to(ins.bundle, target_is_directory=True)
    before = tree(ins.dir)
    code, err = cli(capsys, "render", ins.bundle, "-o", ins.dir / "link.btfc" / "r.png")
    assert code == 2 and "is inside the input" in err, err
    assert tree(ins.dir) == before


@pytest.mark.parametrize(
    "command",
    [
        lambda i, o: ["quilt-image", i.image, "-o", o, "--seams", o, *QUILT],
        lambda i, o: ["quilt-image", i.image, "-o", o, "--map", o, *QUILT],
        lambda i, o: ["synthesize", i.bundle, "-o", o, "--preview", o, *QUILT],
        lambda i, o: ["render", i.bundle, "-o", o, "--turntable", o],
        lambda i, o: ["evaluate-compression", i.store, "-o", o, "--side-by-side", o],
    ],
    ids=[
        "quilt-seams",
        "quilt-map",
        "synthesize-preview",
        "render-turntable",
        "evaluate-side-by-side",
    ],
)
def test_two_outputs_on_one_path_are_refused_before_anything_is_written(ins, capsys, command):
    before = tree(ins.dir)
    out = ins.dir / "a.png"
    code, err = cli(capsys, *command(ins, out))
    assert code == 2 and "two outputs cannot share one path" in err, err
    assert not os.path.lexists(out)
    assert tree(ins.dir) == before


def test_an_interrupt_while_a_map_goes_into_a_bundle_leaves_it_whole(ins, capsys, monkeypatch):
    from btfquilt.compress import bundle as bundle_io

    real = bundle_io.atomic_file

    @contextlib.contextmanager
    def interrupted_after_the_map(path, force=False, **kw):
        with real(path, force, **kw) as tmp:
            yield tmp
        if Path(path).name != "manifest.json":  # the map is in, its manifest entry is not
            signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(bundle_io, "atomic_file", interrupted_after_the_map)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # xdist ignores it
    try:
        code, err = cli(capsys, "synthesize", ins.bundle, *QUILT)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert code == 130 and "interrupted" in err, err
    qm = bundle_io.load_quilting_map(ins.bundle)  # the manifest names this map, its hash too
    assert qm is not None and qm.size == (16, 16)


# -- symbolic links ----------------------------------------------------------------------------


def test_a_symlink_output_is_not_replaced(ins, capsys):
    target = ins.dir / "target.png"
    target.write_bytes(b"mine")
    (ins.dir / "file-link.png").symlink_to(target)
    (ins.dir / "store-link.btf.zarr").symlink_to(ins.store, target_is_directory=True)
    (ins.dir / "dangling.png").symlink_to(ins.dir / "nowhere.png")
    before = tree(ins.dir)
    for args in (
        ["preview", ins.store, "-o", ins.dir / "file-link.png"],
        ["quilt-image", ins.image, "-o", ins.dir / "dangling.png", *QUILT],
        [*SAMPLE, "-o", ins.dir / "store-link.btf.zarr"],  # its target is the input: no matter
    ):
        code, err = cli(capsys, *args, "--force")
        assert code == 2 and "symbolic link" in err, (args, err)
    code, err = cli(capsys, *SAMPLE, "-o", ins.dir / "file-link.png", "--force")
    assert code == 2 and "symbolic link" in err, err
    assert tree(ins.dir) == before


# -- SIGTERM and SIGHUP ------------------------------------------------------------------------


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["TERM", "HUP"])
def test_sigterm_and_sighup_clean_up_like_ctrl_c(tmp_path, signum):
    out = tmp_path / "big.btf.zarr"
    cmd = [sys.executable, "-m", "btfquilt", "sample", "--size", "64", "--supersample", "1",
           "-o", str(out)]  # fmt: skip
    with OnTerminal(cmd) as p:
        p.wait_for(*bar_count("sample", 1))  # the store is being written
        assert [q.name.endswith(".tmp") for q in tmp_path.iterdir()] == [True]
        p.send_signal(signum)
        code, err = p.finish()
    assert code == 128 + signum, err
    assert "interrupted" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


# -- what a killed run left ---------------------------------------------------------------------


def _left_by(pid: int, path: Path, what: str = "tmp") -> Path:
    """A temporary name of :func:`temporary_path` for ``path``, as process ``pid`` made it."""
    name = _atomic.temporary_path(path).name
    name = name.replace(f"-{os.getpid()}-", f"-{pid}-", 1).removesuffix(".tmp") + f".{what}"
    return path.with_name(name)


def test_a_killed_runs_leftovers_are_removed_by_the_next_run(tmp_path, capsys):
    dead, live = dead_pid(), os.getpid()
    out = tmp_path / "S.btf.zarr"
    stale = _left_by(dead, out)
    stale.mkdir()
    (stale / "zarr.json").write_text("{}")
    stale_file = _left_by(dead, tmp_path / "x.png")
    stale_file.write_bytes(b"half a png")
    running = _left_by(live, out)
    running.mkdir()
    host = "000000" if _atomic.HOST_TAG != "000000" else "111111"
    other_host = tmp_path / re.sub(r"btfquilt-[0-9a-f]{6}-", f"btfquilt-{host}-", stale.name)
    other_host.mkdir()
    for p in (stale, stale_file, running, other_host):
        assert _atomic._TEMPORARY.fullmatch(p.name), p.name
    mine = tmp_path / f".S.btf.zarr.btfquilt-{dead}.tmp"  # not of the pattern: the user's
    mine.mkdir()
    code, err = cli(capsys, *SAMPLE, "-o", out)
    assert code == 0, err
    assert not os.path.lexists(stale) and not os.path.lexists(stale_file)
    assert running.is_dir() and other_host.is_dir() and mine.is_dir()
    assert (out / "zarr.json").is_file()


def test_a_replacement_cut_short_is_undone_or_finished(tmp_path):
    dead = dead_pid()
    # Killed after moving the old output aside, before the new one got in place: put back.
    back = tmp_path / "a.png"
    aside = _left_by(dead, back, "old")
    aside.write_bytes(b"old a")
    # Killed after the new one got in place, before the old one was removed: remove it.
    done = tmp_path / "b.png"
    done.write_bytes(b"new b")
    gone = _left_by(dead, done, "old")
    gone.write_bytes(b"old b")
    assert sorted(_atomic.remove_stale(tmp_path)) == sorted([aside, gone])
    assert back.read_bytes() == b"old a" and done.read_bytes() == b"new b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.png"]
