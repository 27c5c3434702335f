"""MP4 output: frames in, H.264 out, atomically."""

import gc
import warnings

import imageio_ffmpeg
import numpy as np
import pytest

from btfquilt.errors import BtfquiltError
from btfquilt.render.video import write_video


def _frames(n=10, h=24, w=32):
    for i in range(n):
        f = np.zeros((h, w, 3), np.uint8)
        f[..., 0] = 20 * i
        f[:, : w // 2, 1] = 255
        yield f


def _read(path):
    """The metadata and frames, read with imageio-ffmpeg."""
    # read_frames leaves ffmpeg's pipes open when ffmpeg has already exited (imageio-ffmpeg
    # 0.6 to 0.8): let them be collected here, with their ResourceWarning silenced.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ResourceWarning)
        reader = imageio_ffmpeg.read_frames(str(path))
        try:
            meta = next(reader)
            w, h = meta["size"]
            frames = [np.frombuffer(b, np.uint8).reshape(h, w, 3) for b in reader]
        finally:
            reader.close()
        del reader
        gc.collect()
    return meta, frames


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_write_and_read_back(tmp_path):
    path = tmp_path / "turntable.mp4"
    assert write_video(_frames(), path, fps=24) == path
    meta, frames = _read(path)
    assert len(frames) == 10
    assert meta["codec"].startswith("h264") and meta["pix_fmt"].startswith("yuv420p")
    assert meta["size"] == (32, 24) and meta["fps"] == 24
    # near-lossless: the last frame's colours come back
    assert abs(int(frames[-1][12, 4, 0]) - 180) < 8 and frames[-1][12, 4, 1] > 240
    assert _leftovers(tmp_path) == []


def test_existing_output_needs_force(tmp_path):
    path = tmp_path / "v.mp4"
    path.write_bytes(b"old")
    with pytest.raises(BtfquiltError, match=r"already exists.*--force"):
        write_video(_frames(), path)
    assert path.read_bytes() == b"old"
    write_video(_frames(4), path, force=True)
    assert len(_read(path)[1]) == 4
    assert _leftovers(tmp_path) == []


def test_bad_frames(tmp_path):
    path = tmp_path / "v.mp4"
    with pytest.raises(BtfquiltError, match="frames: frame size 31x24, expected an even"):
        write_video(_frames(h=24, w=31), path)
    with pytest.raises(BtfquiltError, match="frames: no frames"):
        write_video([], path)
    with pytest.raises(BtfquiltError, match=r"frames: frame 0: .*float32.*uint8 \(H, W, 3\)"):
        write_video([np.zeros((4, 4, 3), np.float32)], path)

    def mixed():
        yield from _frames(3)
        yield np.zeros((10, 10, 3), np.uint8)

    with pytest.raises(
        BtfquiltError, match=r"frame 3: shape \(10, 10, 3\), expected \(24, 32, 3\)"
    ):
        write_video(mixed(), path)
    with pytest.raises(BtfquiltError, match=r"path: suffix '.avi'"):
        write_video(_frames(), tmp_path / "v.avi")
    assert list(tmp_path.iterdir()) == []


def test_interrupt_removes_the_temporary_file(tmp_path):
    def interrupted():
        yield from _frames(3)
        raise KeyboardInterrupt

    path = tmp_path / "v.mp4"
    with pytest.raises(KeyboardInterrupt):
        write_video(interrupted(), path)
    assert list(tmp_path.iterdir()) == []
