"""The whole pipeline as one job (``uav-demo``): stage commands, child environments, checks.

``uav_lerobot.demo`` runs the stages; this package holds the pieces that do not run anything
(:mod:`~uav_lerobot.pipeline.helpers`) and the policy push/pull used by the Hub stage
(:mod:`~uav_lerobot.pipeline.policy_hub`, ``python -m uav_lerobot.pipeline.policy_hub``).
Nothing here imports LeRobot or ``huggingface_hub`` at import time.
"""

from uav_lerobot.pipeline.helpers import (
    child_env,
    display_command,
    last_log_line,
    tree_differences,
    tree_digest,
)

__all__ = ["child_env", "display_command", "last_log_line", "tree_digest", "tree_differences"]
