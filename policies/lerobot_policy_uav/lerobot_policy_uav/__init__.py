"""LeRobot policy plugin for uav-lerobot: the ``uav_bc`` policy (``uav_sac`` lands with its issue).

LeRobot imports this package before parsing its CLIs (the distribution name starts with
``lerobot_policy_``): importing the configuration registers ``--policy.type=uav_bc`` and
importing the processor registers the ``uav_observation_processor`` step that saved
pipelines name. The network (:mod:`lerobot_policy_uav.networks`) is shared with ``uav_sac``.
"""

from lerobot_policy_uav.configuration_uav_bc import UAVBCConfig
from lerobot_policy_uav.networks import UAVActor, UAVEncoder, UAVNetworkSpec
from lerobot_policy_uav.processor_uav_bc import (
    UAVObservationProcessorStep,
    make_uav_bc_pre_post_processors,
)

__all__ = [
    "UAVActor",
    "UAVBCConfig",
    "UAVEncoder",
    "UAVNetworkSpec",
    "UAVObservationProcessorStep",
    "make_uav_bc_pre_post_processors",
]
