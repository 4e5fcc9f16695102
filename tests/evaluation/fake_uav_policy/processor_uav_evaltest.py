"""Processors of the ``uav_evaltest`` test policy: LeRobot's default pipelines."""

from lerobot.processor import make_default_pre_post_processors


def make_uav_evaltest_pre_post_processors(config, dataset_stats=None):
    """Rename -> batch -> device -> normalize, and unnormalize -> cpu."""
    return make_default_pre_post_processors(config, dataset_stats, normalizer_device=config.device)
