"""Test-wide set-up: offscreen rendering. MuJoCo reads MUJOCO_GL when it is first imported,
so it is set here, before any test module imports MuJoCo."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
