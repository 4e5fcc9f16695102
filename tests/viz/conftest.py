"""Fixtures of the viz tests: Rerun analytics off, strict mode on, and .rrd read-back helpers.

Rerun has no environment switch for analytics (``RERUN_ANALYTICS`` is not read by 0.33; its
switches are the config file and ``CI``): ``rerun analytics disable`` is run once against a
private config directory (``XDG_CONFIG_HOME``/``XDG_DATA_HOME``), offline, which both this
process and every CLI subprocess then use.
"""

from __future__ import annotations

import subprocess
from collections.abc import Iterator

import pytest
import rerun as rr

from uav_lerobot.viz.viewer import rerun_executable


@pytest.fixture(scope="session", autouse=True)
def rerun_offline(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Private Rerun config with analytics disabled, and strict mode (also for subprocesses)."""
    base = tmp_path_factory.mktemp("rerun_home")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("XDG_CONFIG_HOME", str(base / "config"))
        mp.setenv("XDG_DATA_HOME", str(base / "data"))
        mp.setenv("RERUN_STRICT", "1")
        subprocess.run(
            [rerun_executable(), "analytics", "disable"], check=True, capture_output=True
        )
        rr.set_strict_mode(True)
        yield
