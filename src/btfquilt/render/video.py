"""MP4 video (H.264, yuv420p) from frames, through the ffmpeg binary that imageio-ffmpeg ships.

The output is written under a temporary name beside the target and renamed at the end; an
error or Ctrl-C removes it, and an existing output is refused without ``force``.
"""

from __future__ import annotations

import os
import subprocess
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from .._atomic import FILE, atomic_file, check_output
from .._progress import progress_bar
from ..errors import BtfquiltError

__all__ = ["write_video"]


def _check_frame(
    frame: object, index: int, shape: tuple[int, ...] | None, path: Path
) -> np.ndarray:
    a = np.asarray(frame)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
        raise BtfquiltError(
            f"frame {index}: shape {a.shape} dtype {a.dtype}, expected uint8 (H, W, 3) sRGB",
            path=path,
            field="frames",
        )
    if shape is not None and a.shape != shape:
        raise BtfquiltError(
            f"frame {index}: shape {a.shape}, expected {shape} as the first frame",
            path=path,
            field="frames",
        )
    if shape is None and (a.shape[0] % 2 or a.shape[1] % 2):
        raise BtfquiltError(
            f"frame size {a.shape[1]}x{a.shape[0]}, expected an even width and height "
            "(H.264 in yuv420p)",
            path=path,
            field="frames",
        )
    return np.ascontiguousarray(a)


def write_video(
    frames: Iterable[np.ndarray],
    path: str | os.PathLike[str],
    fps: float = 30,
    force: bool = False,
    *,
    crf: int = 18,
    total: int | None = None,
    progress: bool | None = None,
) -> Path:
    """Write frames as an H.264 MP4 video (yuv420p, playable everywhere).

    Parameters
    ----------
    frames : iterable of uint8 (H, W, 3) arrays
        sRGB frames, all of one size with even H and W; consumed lazily (one frame in memory).
    path : path-like
        The output, ending in ``.mp4``.
    fps : float
        Frames per second.
    force : bool
        Replace an existing output.
    crf : int
        x264's constant rate factor, 0 (lossless) to 51; 18 looks lossless.
    total : int, optional
        The number of frames, for the progress bar.
    progress : bool, optional
        Show a progress bar; None: only on a terminal.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    BtfquiltError
        For an existing output without ``force``, bad frames (field 'frames') or an ffmpeg
        failure.
    """
    import imageio_ffmpeg

    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise BtfquiltError(f"suffix {path.suffix!r}, expected '.mp4'", path=path, field="path")
    if not (fps > 0 and np.isfinite(fps)):
        raise BtfquiltError(f"got {fps!r}, expected frames per second > 0", path=path, field="fps")
    if not (isinstance(crf, int) and 0 <= crf <= 51):
        raise BtfquiltError(f"got {crf!r}, expected an integer in [0, 51]", path=path, field="crf")
    check_output(path, force, FILE)  # before any frame is made
    items = iter(progress_bar(frames, total=total, desc=path.name, unit="frame", enabled=progress))
    first = next(items, None)
    if first is None:
        raise BtfquiltError("no frames, expected at least one", path=path, field="frames")
    shape: tuple[int, ...] | None = None
    first_frame = _check_frame(first, 0, shape, path)
    shape = first_frame.shape
    count = 0
    with atomic_file(path, force=force) as tmp:
        writer = imageio_ffmpeg.write_frames(
            str(tmp),
            (int(shape[1]), int(shape[0])),
            fps=float(fps),
            codec="libx264",
            pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p",
            quality=None,
            macro_block_size=1,  # sizes are checked to be even; never rescale
            ffmpeg_log_level="error",
            # The temporary name has no .mp4 suffix: name the container.
            output_params=["-crf", str(crf), "-movflags", "+faststart", "-f", "mp4"],
        )
        try:
            writer.send(None)  # start ffmpeg
            writer.send(first_frame)
            count = 1
            for frame in items:
                writer.send(_check_frame(frame, count, shape, path))
                count += 1
        except BtfquiltError:
            raise
        except (OSError, RuntimeError) as e:
            raise BtfquiltError(f"ffmpeg failed after {count} frames: {e}", path=path) from e
        finally:
            writer.close()  # ends ffmpeg: waits for it to finish the file, or stops it
        _check_readable(tmp, path)
    return path


def _check_readable(tmp: Path, path: Path) -> None:
    """Fail unless ffmpeg can open what it wrote (write_frames does not report its exit code)."""
    import imageio_ffmpeg

    # `ffmpeg -i FILE` with no output describes the file's streams (and exits 1).
    probe = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(tmp)],
        capture_output=True,
        text=True,
        errors="replace",
        check=False,
    )
    if "Video: h264" not in probe.stderr:
        last = (probe.stderr.strip().splitlines() or ["no output"])[-1]
        raise BtfquiltError(f"ffmpeg wrote no readable H.264 video ({last})", path=path)
