"""uav-lerobot: UAV indoor exploration with MuJoCo and the LeRobot ecosystem.

Importing the package registers the gymnasium env ``uav_lerobot/Explore-v0``.

Sensing is ray casting, never OpenGL, so ``MUJOCO_GL`` defaults to ``disable`` (a value the user
set is kept). Otherwise ``import mujoco`` loads GLFW, whose loader starts a Python subprocess to
check the library's version: in every eval worker, and one that prints a ``BrokenPipeError``
traceback when Ctrl-C stops the run while it is still importing.
"""

import os

os.environ.setdefault("MUJOCO_GL", "disable")

from uav_lerobot.envs.registration import register_envs  # noqa: E402

__version__ = "0.1.0"

register_envs()
