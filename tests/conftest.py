"""Test-wide settings: offscreen rendering on the CPU, quiet robosuite, small thread pools."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
