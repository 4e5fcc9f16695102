"""Importing the package (and the env, which imports MuJoCo): the env is registered and MuJoCo's
OpenGL stack stays unloaded unless the user asks for it."""

from __future__ import annotations

import os
import subprocess
import sys

PROBE = (
    "import sys, gymnasium, uav_lerobot.envs.explore_env; "
    "print('glfw' in sys.modules, 'uav_lerobot/Explore-v0' in gymnasium.registry)"
)


def _probe(env: dict[str, str]) -> str:
    out = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, env=env, timeout=120
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_import_registers_the_env_without_loading_glfw() -> None:
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    assert _probe(env) == "False True"


def test_a_mujoco_gl_the_user_set_is_kept() -> None:
    assert _probe({**os.environ, "MUJOCO_GL": "glfw"}) == "True True"
