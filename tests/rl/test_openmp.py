"""The learner's OpenMP wait settings (uav_lerobot/rl/openmp.py)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from uav_lerobot.rl.openmp import SPIN_COUNT, openmp_wait_environment


def test_linux_spins_briefly_when_the_user_chose_nothing():
    assert openmp_wait_environment({"PATH": "/bin"}, "linux") == {"GOMP_SPINCOUNT": str(SPIN_COUNT)}


def test_other_platforms_sleep_at_once():
    assert openmp_wait_environment({}, "darwin") == {"OMP_WAIT_POLICY": "PASSIVE"}


@pytest.mark.parametrize(
    "chosen",
    [{"OMP_WAIT_POLICY": "ACTIVE"}, {"OMP_WAIT_POLICY": "PASSIVE"}, {"GOMP_SPINCOUNT": "0"}],
)
@pytest.mark.parametrize("platform", ["linux", "darwin"])
def test_a_users_choice_is_kept(chosen, platform):
    assert openmp_wait_environment(chosen, platform) == {}


def test_configure_runs_before_torch_in_the_finetune_cli():
    """A fresh interpreter: importing `uav-finetune`'s CLI module loads no torch, so the
    variables it sets are there when torch's OpenMP runtime reads them."""
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
    code = (
        "import os, sys\n"
        "import uav_lerobot.rl.cli\n"
        "from uav_lerobot.rl.openmp import configure_openmp_wait\n"
        "assert 'torch' not in sys.modules\n"
        "configure_openmp_wait()\n"
        "print(os.environ.get('GOMP_SPINCOUNT'), os.environ.get('OMP_WAIT_POLICY'))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout.split()
    linux = sys.platform.startswith("linux")
    assert out == ([str(SPIN_COUNT), "None"] if linux else ["None", "PASSIVE"])
