"""How the learner's idle OpenMP threads wait: set before torch loads."""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping

#: Busy-wait iterations of an idle libgomp thread before it sleeps (libgomp's own figure for
#: an oversubscribed machine). Enough to bridge the gaps between the many small parallel
#: regions of one update; short enough that a spinning thread does not hold the core of the
#: vector env's worker, or of another process, for long.
SPIN_COUNT = 1000


def openmp_wait_environment(environ: Mapping[str, str], platform: str = sys.platform) -> dict:
    """The variables to add to ``environ`` so that idle OpenMP threads spin briefly, then
    sleep; none when the user already chose (``OMP_WAIT_POLICY`` or ``GOMP_SPINCOUNT``).

    With ``OMP_WAIT_POLICY=PASSIVE`` each parallel region of an update wakes its threads from
    sleep, which made a 100k-step run 19 % slower on a 2-vCPU machine (docs/sac.md); with
    libgomp's default (300,000 spins) or ``ACTIVE`` the idle threads take the cores that the
    env steps and other processes need, and an update on a busy machine gets several times
    slower.
    ``GOMP_SPINCOUNT`` is libgomp's, the OpenMP runtime of torch's Linux wheels; on other
    platforms this falls back to ``PASSIVE``.
    """
    if "OMP_WAIT_POLICY" in environ or "GOMP_SPINCOUNT" in environ:
        return {}
    if platform.startswith("linux"):
        return {"GOMP_SPINCOUNT": str(SPIN_COUNT)}
    return {"OMP_WAIT_POLICY": "PASSIVE"}


def configure_openmp_wait() -> None:
    """Apply :func:`openmp_wait_environment` to this process. Call it before torch is
    imported: the OpenMP runtime reads these variables once, when it loads."""
    os.environ.update(openmp_wait_environment(os.environ))
