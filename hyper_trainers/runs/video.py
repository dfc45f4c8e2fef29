"""A replayed episode's frames, kept within bounds, and the GIF or MP4 they are written to."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hyper_trainers.core.limits import (
    MemoryLimitError,
    check_memory,
    count,
    format_bytes,
    memory_budget,
)
from hyper_trainers.runs.saved import (
    ReplayError,
)

#: the most frames a video keeps by default (``--frame-skip`` 0): longer episodes are thinned
VIDEO_FRAMES = 300


class FrameRecorder:
    """An episode's frames kept as they are rendered, within bounds: every ``skip``-th frame,
    or with ``skip`` 0 at most :data:`VIDEO_FRAMES` evenly spaced (the stride doubles as the
    episode grows, so at most twice that are held); the last frame always. Frames that would
    take more than the memory budget (twice: the video writer copies them) raise ReplayError
    as soon as they would, before the episode goes on."""

    def __init__(self, skip: int = 0) -> None:
        self.skip = int(skip)
        self.stride = self.skip or 1
        self.kept: list[np.ndarray] = []
        self.seen = 0
        self.last: np.ndarray | None = None
        self._budget = memory_budget()

    def add(self, frame: Any) -> None:
        index, self.seen = self.seen, self.seen + 1
        self.last = frame
        if index % self.stride:
            return
        self.kept.append(frame)
        if not self.skip and len(self.kept) > 2 * VIDEO_FRAMES:
            self.kept, self.stride = self.kept[::2], self.stride * 2
        nbytes = getattr(frame, "nbytes", 0)
        try:
            check_memory(
                f"--frame-skip {self.skip}: a video of {count(len(self.kept))}+ frames of "
                f"{format_bytes(nbytes)}",
                2.0 * nbytes * len(self.kept),
                hint="give a larger --frame-skip",
                budget=self._budget,
            )
        except MemoryLimitError as error:
            raise ReplayError(str(error)) from None

    def frames(self) -> tuple[list[np.ndarray], int]:
        """The frames to write and the stride they were taken at."""
        kept, stride = list(self.kept), self.stride
        if not self.skip and len(kept) > VIDEO_FRAMES:
            extra = -(-len(kept) // VIDEO_FRAMES)
            kept, stride = kept[::extra], stride * extra
        if self.seen > 1 and (self.seen - 1) % stride:
            assert self.last is not None, "set by every add"
            kept.append(self.last)  # always show where the episode ended
        return kept, stride


def check_video(path: Path) -> None:
    """Refuse a video file this machine cannot write, before any episode is played."""
    suffix = Path(path).suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ReplayError(f"--video: unknown format '{suffix}'; use .gif or .mp4")
    if suffix == ".mp4":
        try:
            import imageio.v2  # noqa: F401

            # the video extra's encoder: absent without it, as this refusal says
            import imageio_ffmpeg  # noqa: F401  # pyright: ignore[reportMissingImports]
        except ImportError:
            raise ReplayError(
                "MP4 needs an ffmpeg encoder: pip install imageio imageio-ffmpeg (or write .gif)"
            ) from None


def write_video(path: Path, frames: Sequence[np.ndarray], fps: float) -> Path:
    """A GIF (Pillow) or an MP4 (imageio with its ffmpeg plugin) of ``frames`` (H, W, 3)."""
    path = Path(path)
    check_video(path)
    suffix = path.suffix.lower()
    if suffix == ".gif":
        from PIL import Image

        images = [Image.fromarray(np.asarray(f, np.uint8)) for f in frames]
        images[0].save(
            path,
            save_all=True,
            append_images=images[1:],
            duration=max(20, round(1000 / fps)),
            loop=0,
            optimize=False,
        )
        return path
    import imageio.v2 as imageio

    imageio.mimsave(path, list(frames), fps=fps, macro_block_size=1)
    return path
