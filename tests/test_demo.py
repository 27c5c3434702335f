"""The main job on a reduced size: every stage runs, the report shows every figure offline."""

from __future__ import annotations

import html
import json
import time

import pytest

from btfquilt.cli import main
from btfquilt.demo import DemoOptions, run_demo
from btfquilt.errors import BtfquiltError

pytestmark = pytest.mark.slow

SMALL = DemoOptions(size=16, patch=8, output_size=64, render_size=128, frames=4, rd_crop=16)


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """The demo's folder, its result, and the seconds the whole run took."""
    out = tmp_path_factory.mktemp("demo")
    t0 = time.perf_counter()
    result = run_demo(out, SMALL)
    return out, result, time.perf_counter() - t0


def test_every_stage_runs_and_reports_what_it_made(demo):
    out, result, wall = demo
    names = [r["stage"] for r in result["stages"]]
    assert len(set(names)) == 9
    # What each stage took (rounded to 0.01 s) adds up to most of the run, never more.
    seconds = [r["seconds"] for r in result["stages"]]
    assert min(seconds) >= 0 and 0.5 * wall < sum(seconds) <= wall + 0.01 * len(seconds)
    m = result["metrics"]
    assert m["compression_paper"]["ratio"] > 1 and m["compression_balanced"]["ratio"] > 10
    assert 0 < m["synthesis"]["seam_ratio"] < m["synthesis"]["seam_ratio_random"]
    names = ("report.html", "turntable.mp4", "fig4-torus-knot.png", "rate-distortion.png")
    for name in (*names, "fig4-torus-knot-studio.png"):
        assert (out / name).stat().st_size > 1000
    assert json.loads((out / "metrics.json").read_text())["metrics"]["synthesis"]


def test_the_report_shows_every_figure_in_a_browser_without_network(demo, browser):
    out, _, _ = demo
    page = browser.new_page()
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("requestfailed", lambda r: errors.append(r.url))
    page.goto((out / "report.html").as_uri())
    page.wait_for_load_state("load")
    images = page.eval_on_selector_all(
        "img", "els => els.map(e => [e.getAttribute('src'), e.complete && e.naturalWidth])"
    )
    assert len(images) >= 10
    assert all(w and w > 0 for _, w in images), images
    assert not [u for u in errors if u.startswith("http")]  # nothing fetched from a network
    page.close()


def test_outputs_are_not_overwritten_without_force(demo):
    out, _, _ = demo
    with pytest.raises(BtfquiltError, match="exists"):
        run_demo(out, SMALL)


def test_a_patch_larger_than_the_sample_is_refused(tmp_path, capsys):
    assert main(["demo", "-o", str(tmp_path), "--size", "16", "--patch", "32"]) == 2
    assert "patch" in capsys.readouterr().err


def test_the_report_s_ratios_and_stage_times_agree_with_the_commands_own(demo):
    from btfquilt.compress.config import RATIO_DEFINITION
    from btfquilt.viewer.site import load_inputs

    out, result, _ = demo
    m, report = result["metrics"], (out / "report.html").read_text()
    ratio = m["compression_balanced"]["ratio"]
    assert load_inputs(out / "balanced.btfc", dense=False).info["ratio"] == ratio
    (point,) = [p for p in m["rate_distortion"] if p["method"] == "preset balanced"]
    assert point["ratio"] == ratio  # the sweep's crop is the whole sample here
    assert f"<td>{ratio:.2f}:1</td>" in report and html.escape(RATIO_DEFINITION) in report
    for row in result["stages"]:
        assert sum(row["parts"].values()) <= row["seconds"] + 0.01 * (len(row["parts"]) + 1)
    (synth,) = [r for r in result["stages"] if r["stage"].startswith("synthesize")]
    assert set(synth["parts"]) >= {"features", "quilt"}
