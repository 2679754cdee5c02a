"""Test-wide set-up: offscreen rendering. MuJoCo reads MUJOCO_GL when it is first imported,
so it is set here, before any test module imports MuJoCo."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

#: MuJoCo's warnings during the tests (it would write them to MUJOCO_LOG.TXT in the working folder)
MUJOCO_WARNINGS: list[str] = []
mujoco.set_mju_user_warning(lambda text: MUJOCO_WARNINGS.append(str(text)))
