"""`btfquilt synthesize BUNDLE` stores its map in the bundle, where `render`, `view` and `export`
find it; `-o NAME.qmap.npz` writes a file instead; a command that falls back to the identity map
says so; no default output name collides with another command's."""

from __future__ import annotations

import json
import os
import shutil
import warnings
from pathlib import Path

import pytest
from tolerances import SECONDS_ROUNDING

from btfquilt.cli import main
from btfquilt.errors import BtfquiltWarning

SYNTH = ["--size", "40", "--patch", "16"]
RENDER = ["--size", "48x32"]
IDENTITY = "holds no Quilting Map"


def tree(root: Path) -> dict[str, bytes | None]:
    """Every path under ``root``: a file's bytes, None a folder."""
    return {
        str(p.relative_to(root)): None if p.is_dir() else p.read_bytes()
        for p in sorted(root.rglob("*"))
    }


def run(capsys, *args: object) -> tuple[int, dict, str]:
    """Exit status, the --json summary ({} without one) and stderr of ``btfquilt ARGS``."""
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, json.loads(out) if out.startswith("{") else {}, err


@pytest.fixture
def folder(pebbles16_paper, tmp_path) -> Path:
    """A user's folder, as the README leaves it: the store and its bundle (no map yet)."""
    for name in ("S.btf.zarr", "v.btfc"):
        shutil.copytree(pebbles16_paper / name, tmp_path / name)
    return tmp_path


def test_the_map_goes_into_the_bundle_and_render_shows_it(folder, capsys):
    bundle, other = folder / "v.btfc", folder / "w.btfc"
    shutil.copytree(bundle, other)
    code, summary, err = run(capsys, "synthesize", bundle, *SYNTH, "--json")
    assert code == 0, err
    assert summary["in_bundle"] and summary["output"] == str(bundle / "quilting_map.bin")
    assert summary["preview"] is None

    # The same map as a file, from a copy of the bundle, which stays as it was.
    before = tree(other)
    qmap = folder / "w.qmap.npz"
    code, summary, err = run(capsys, "synthesize", other, "-o", qmap, *SYNTH, "--json")
    assert code == 0, err
    assert summary["output"] == str(qmap) and not summary["in_bundle"]
    assert tree(other) == before

    stored, given, identity = folder / "stored.png", folder / "given.png", folder / "raw.png"
    code, shown, err = run(capsys, "render", bundle, "-o", stored, *RENDER, "--json")
    assert code == 0 and IDENTITY not in err, err
    code, _, err = run(capsys, "render", other, "--qmap", qmap, "-o", given, *RENDER, "--json")
    assert code == 0 and IDENTITY not in err, err
    assert shown["material"]["output"] == [40, 40]
    assert stored.read_bytes() == given.read_bytes()

    code, raw, err = run(capsys, "render", other, "-o", identity, *RENDER, "--json")
    assert code == 0 and raw["material"]["output"] == [16, 16]
    (line,) = [s for s in err.splitlines() if IDENTITY in s]
    assert line.startswith("btfquilt render: warning: ") and f"btfquilt synthesize {other}" in line
    assert identity.read_bytes() != stored.read_bytes()


def test_replacing_a_stored_map_needs_force(folder, capsys):
    from btfquilt.compress.bundle import load_quilting_map

    bundle = folder / "v.btfc"
    assert run(capsys, "synthesize", bundle, *SYNTH)[0] == 0
    first = load_quilting_map(bundle)
    before = tree(bundle)
    code, _, err = run(capsys, "synthesize", bundle, *SYNTH, "--seed", "1")
    assert code == 2 and "already holds a Quilting Map" in err and "--force" in err, err
    assert "-o NAME.qmap.npz" in err and err.count("\n") == 1
    assert tree(bundle) == before
    # A separate file needs no --force: the stored map stays.
    assert run(capsys, "synthesize", bundle, "-o", folder / "m.qmap.npz", *SYNTH)[0] == 0
    assert tree(bundle) == before
    assert run(capsys, "synthesize", bundle, *SYNTH, "--size", "48", "--force")[0] == 0
    second = load_quilting_map(bundle)
    assert first is not None and first.size == (40, 40)
    assert second is not None and second.size == (48, 48)


def test_view_and_export_say_when_they_show_the_identity_map(folder, capsys):
    from btfquilt.viewer.site import load_inputs

    bundle = folder / "v.btfc"
    with pytest.warns(BtfquiltWarning, match=IDENTITY):
        assert load_inputs(bundle, dense=False).qmap_source == "identity"
    code, _, err = run(capsys, "export", bundle, "--single-file", folder / "raw.html")
    assert code == 0, err
    assert f"btfquilt export: warning: {bundle} {IDENTITY}" in err

    assert run(capsys, "synthesize", bundle, *SYNTH)[0] == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error", BtfquiltWarning)
        assert load_inputs(bundle, dense=False).qmap_source == "bundle"
    code, _, err = run(capsys, "export", bundle, "--single-file", folder / "page.html")
    assert code == 0 and IDENTITY not in err, err


def test_no_default_output_collides_with_the_readmes_preview(folder, capsys):
    """The README's order: `preview -o NAME.png`, then `synthesize`: synthesize writes no file
    of its own beside the bundle, so nothing collides; its preview only where asked."""
    png = folder / "v.png"
    assert run(capsys, "preview", folder / "S.btf.zarr", "-o", png)[0] == 0
    names = sorted(os.listdir(folder))
    code, _, err = run(capsys, "synthesize", folder / "v.btfc", *SYNTH)
    assert code == 0, err
    assert sorted(os.listdir(folder)) == names
    sheet = folder / "synthesis.png"
    code, summary, err = run(capsys, "synthesize", folder / "v.btfc", "-o", folder / "v.qmap.npz",
                             "--preview", sheet, *SYNTH, "--json")  # fmt: skip
    assert code == 0 and summary["preview"] == str(sheet), err
    assert sheet.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_an_output_named_for_another_format_is_refused(folder, capsys):
    before = tree(folder)
    for option, name in (("-o", "m.png"), ("-o", "v.btfc2"), ("--preview", "p.jpg")):
        extra = ["-o", folder / "m.qmap.npz"] if option == "--preview" else []
        code, _, err = run(capsys, "synthesize", folder / "v.btfc", option, folder / name, *extra)
        assert code == 2 and "expected " in err and name in err, err
    assert tree(folder) == before


def test_the_summary_splits_the_total_by_stage(folder, capsys):
    from btfquilt.cli import synth
    from btfquilt.synth.btf_synthesis import SEAM_SAMPLES

    code, summary, err = run(capsys, "synthesize", folder / "v.btfc", *SYNTH, "--json")
    assert code == 0, err
    stages = summary["seconds_by_stage"]
    assert list(stages) == ["import", "load", "features", "quilt", "seam_ratio", "write"]
    assert all(s >= 0 for s in stages.values())
    slack = (len(stages) + 1) * SECONDS_ROUNDING
    assert abs(sum(stages.values()) - summary["seconds"]) <= slack
    # The seam ratio's subset, as the help states it (uniform-24: 16 of 24 views and lights).
    assert synth.SEAM_SAMPLES == SEAM_SAMPLES
    assert summary["seam_ratio_samples"] == {"views": SEAM_SAMPLES, "lights": SEAM_SAMPLES}
    assert 0 < summary["seam_ratio"] < summary["seam_ratio_random"]


def test_the_seam_ratio_subset_spreads_through_each_table():
    from btfquilt.synth.btf_synthesis import seam_samples

    assert seam_samples(81).tolist()[:3] == [0, 5, 11] and seam_samples(81)[-1] == 80
    assert len(seam_samples(81)) == 16 and seam_samples(81, None).tolist() == list(range(81))
    assert seam_samples(7).tolist() == list(range(7))


def test_the_search_takes_scipys_fast_fft_lengths():
    """The search runs on NumPy's FFT (SciPy's start-up is too slow for the command) at the
    lengths SciPy would choose."""
    import scipy.fft

    from btfquilt.synth.search import _fast_len

    assert [_fast_len(n) for n in range(1, 3000)] == [
        scipy.fft.next_fast_len(n, real=True) for n in range(1, 3000)
    ]
