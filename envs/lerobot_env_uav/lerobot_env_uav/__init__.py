"""LeRobot env plugin for uav-lerobot: registers the ``uav_explore`` EnvConfig.

LeRobot's CLIs import every installed distribution named ``lerobot_env_*`` before parsing, so
``--env.type=uav_explore`` works once this distribution is installed.
"""

from lerobot_env_uav.configuration_uav_explore import UavExploreEnvConfig

__all__ = ["UavExploreEnvConfig"]
