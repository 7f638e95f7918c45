"""The kill -9 half of the resume tests: start a run as a child, kill it once a checkpoint
past epoch 1 exists."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from maple_cli import run_folder as rf

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}


def kill_after_first_checkpoint(args: list[str], folder: Path, timeout_s: float) -> None:
    """Run `maple ARGS` in a child; SIGKILL it as soon as `folder` holds a checkpoint of epoch
    >= 1. Fails if the run ends first or no such checkpoint appears within `timeout_s`."""
    cmd = [sys.executable, "-m", "maple_cli", *args]
    proc = subprocess.Popen(
        cmd, cwd=ROOT, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            ckpt = rf.load_checkpoint(folder) if (folder / rf.CHECKPOINT).is_file() else None
            if ckpt is not None and ckpt["counters"]["epoch"] >= 1:
                return
            assert proc.poll() is None, "the run ended before it could be killed"
            time.sleep(0.1)
        raise AssertionError(f"no checkpoint past epoch 1 within {timeout_s:.0f} s")
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
