"""uav-lerobot: UAV indoor exploration with MuJoCo and the LeRobot ecosystem.

Importing the package registers the gymnasium env ``uav_lerobot/Explore-v0``.
"""

from uav_lerobot.envs.registration import register_envs

__version__ = "0.1.0"

register_envs()
