"""LeRobot policy plugin for uav-lerobot: the ``uav_bc`` and ``uav_sac`` policies.

LeRobot imports this package before parsing its CLIs (the distribution name starts with
``lerobot_policy_``): importing the configurations registers ``--policy.type=uav_bc`` and
``uav_sac``, and importing the processor registers the ``uav_observation_processor`` step that
saved pipelines name. The network (:mod:`lerobot_policy_uav.networks`) is shared: ``uav_sac``'s
actor is exactly ``uav_bc``'s.
"""

from lerobot_policy_uav.configuration_uav_bc import UAVBCConfig
from lerobot_policy_uav.configuration_uav_sac import UAVSACConfig
from lerobot_policy_uav.networks import UAVActor, UAVCritic, UAVEncoder, UAVNetworkSpec
from lerobot_policy_uav.processor_uav_bc import (
    UAVObservationProcessorStep,
    make_uav_bc_pre_post_processors,
)

__all__ = [
    "UAVActor",
    "UAVBCConfig",
    "UAVCritic",
    "UAVEncoder",
    "UAVNetworkSpec",
    "UAVObservationProcessorStep",
    "UAVSACConfig",
    "make_uav_bc_pre_post_processors",
]
