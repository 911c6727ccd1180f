"""Where an animation's frames go: a video file (imageio + imageio-ffmpeg) or PNG images.

.mp4 / .mkv / .mov / .webm / .avi   one video (H.264, VP9 for .webm), written under a
                                    temporary name next to it and renamed when complete
.gif                                 an animated GIF (Pillow), same temporary-name rule
name_%04d.png (a printf pattern)    one PNG per frame, each written atomically
a folder (existing, or ending in /) frame_0000.png … inside it
"""

from __future__ import annotations

import contextlib
import re
from pathlib import Path

import numpy as np

from lumifolia.cache import atomic_path
from lumifolia.errors import LumifoliaError

VIDEO_SUFFIXES = {".mp4": "libx264", ".mkv": "libx264", ".mov": "libx264", ".avi": "libx264"}
VIDEO_SUFFIXES[".webm"] = "libvpx-vp9"
_PATTERN = re.compile(r"%0?\d*d")


def output_kind(out: str) -> str:
    """ "video", "gif", "pattern" or "folder" for an ``--out`` value (LumifoliaError if none)."""
    path = Path(out)
    suffix = path.suffix.lower()
    if suffix in VIDEO_SUFFIXES:
        return "video"
    if suffix == ".gif":
        return "gif"
    if suffix == ".png":
        if len(_PATTERN.findall(path.name)) != 1:
            raise LumifoliaError(
                f"--out {out}: an image sequence needs one frame-number pattern, "
                "e.g. day_%04d.png (or give a folder)"
            )
        return "pattern"
    if str(out).endswith(("/", "\\")) or path.is_dir() or suffix == "":
        return "folder"
    raise LumifoliaError(
        f"--out {out}: use a video (.mp4, .mkv, .mov, .avi, .webm), .gif, a name_%04d.png "
        "pattern or a folder"
    )


def check_size(kind: str, width: int, height: int) -> None:
    if kind == "video" and (width % 2 or height % 2):
        # yuv420p halves the chroma planes: ffmpeg refuses odd sizes (imageio would rescale)
        raise LumifoliaError(
            f"--width/--height {width}×{height}: a video needs even sizes (H.264/VP9 in yuv420p)"
        )


def frame_paths(out: str, n: int) -> list[Path]:
    kind = output_kind(out)
    if kind == "pattern":
        path = Path(out)
        return [path.with_name(path.name % i) for i in range(n)]
    if kind == "folder":
        return [Path(out) / f"frame_{i:04d}.png" for i in range(n)]
    return [Path(out)]


class FrameSink:
    """``append(rgb uint8)`` per frame; the output exists (complete) only after ``close()``."""

    def __init__(self, out: str, fps: float, n_frames: int):
        self.out, self.fps, self.kind = str(out), float(fps), output_kind(out)
        self.paths = frame_paths(out, n_frames)
        self.count = 0
        self._stack = contextlib.ExitStack()
        self._writer = None
        if self.kind in ("video", "gif"):
            tmp = self._stack.enter_context(atomic_path(self.paths[0]))
            import imageio.v2 as imageio

            if self.kind == "video":
                self._writer = imageio.get_writer(
                    tmp,
                    format="FFMPEG",
                    fps=self.fps,
                    codec=VIDEO_SUFFIXES[Path(out).suffix.lower()],
                    macro_block_size=2,  # keep the stated size (the default 16 rescales)
                    quality=8,
                    ffmpeg_log_level="error",
                )
            else:
                self._writer = imageio.get_writer(
                    tmp, format="GIF", duration=1000.0 / self.fps, loop=0
                )
        else:
            self.paths[0].parent.mkdir(parents=True, exist_ok=True)

    def append(self, rgb: np.ndarray) -> None:
        rgb = np.ascontiguousarray(rgb, np.uint8)
        if self._writer is not None:
            self._writer.append_data(rgb)
        else:
            from PIL import Image

            with atomic_path(self.paths[self.count]) as tmp:
                Image.fromarray(rgb, "RGB").save(tmp, format="PNG")
        self.count += 1

    def close(self) -> None:
        """Finish the file and rename it into place."""
        if self._writer is not None:
            self._writer.close()
        self._stack.close()

    def abort(self) -> None:
        """Leave nothing half-written: the temporary video goes, finished PNGs stay."""
        if self._writer is not None:
            with contextlib.suppress(Exception):
                self._writer.close()
        self._stack.__exit__(RuntimeError, RuntimeError("aborted"), None)
