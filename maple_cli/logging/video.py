"""Episode videos: one frame per atomic step from robosuite's offscreen renderer, with the
primitive being executed written on the frame, encoded to MP4 with imageio's ffmpeg.

The recorder is the PrimitiveEnv's `on_atomic_step` hook, so a frame shows the state after
each control step, labelled with the call the env is running (`calls`, `call_name`,
`atomic_step`). Rendering is read-only for the physics (it draws
MjData, it does not step it), so a recorded episode is the same episode as an unrecorded one.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

VIDEO_SUFFIX = ".mp4"


class Recorder:
    """Collects labelled frames of one episode from a PrimitiveEnv's simulation, as its
    atomic-step hook: `with env.watching(recorder.grab): ...`."""

    def __init__(self, env, *, width: int, height: int, camera: str) -> None:
        self._env = env
        self._sim = env.env.sim
        self._size = (int(width), int(height))
        self._camera = camera
        self.frames: list[np.ndarray] = []
        self.seconds = 0.0
        """Wall time spent rendering and labelling (the cost a run pays for its videos)."""

    def grab(self) -> None:
        """Render the current state, labelled with the env's running call and step."""
        t0 = time.perf_counter()
        env = self._env
        w, h = self._size
        frame = self._sim.render(width=w, height=h, camera_name=self._camera)[::-1]
        text = f"call {env.calls}: {env.call_name}"
        self.frames.append(label_frame(frame, text, f"step {env.atomic_step}"))
        self.seconds += time.perf_counter() - t0


def camera_names(env) -> list[str]:
    """The cameras of a PrimitiveEnv's task, in the model's order."""
    model = env.env.sim.model
    return [model.camera_id2name(i) for i in range(model.ncam)]


def label_frame(frame: np.ndarray, text: str, corner: str = "") -> np.ndarray:
    """The frame with `text` top left and `corner` top right, white on a dark band."""
    from PIL import Image, ImageDraw, ImageFont

    img = Image.fromarray(np.ascontiguousarray(frame))
    draw = ImageDraw.Draw(img)
    size = max(10, img.height // 20)
    try:
        font = ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: one bitmap size
        font = ImageFont.load_default()
    band = size + 6
    draw.rectangle([0, 0, img.width, band], fill=(0, 0, 0))
    draw.text((4, 2), text, fill=(255, 255, 255), font=font)
    if corner:
        right = draw.textlength(corner, font=font)
        draw.text((img.width - right - 4, 2), corner, fill=(200, 200, 200), font=font)
    return np.asarray(img)


def write_mp4(path: Path, frames: list[np.ndarray], fps: int) -> None:
    """Write the MP4 whole or not at all: into a temporary file beside it, then rename."""
    import imageio.v2 as imageio

    if not frames:
        raise ValueError(f"{path}: no frames to write")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.partial{VIDEO_SUFFIX}")
    try:
        imageio.mimwrite(tmp, frames, fps=fps, macro_block_size=8)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def read_frames(path: Path) -> list[np.ndarray]:
    """The frames of an MP4 (for tests and checks)."""
    import imageio.v2 as imageio

    return list(imageio.mimread(path, memtest=False))
