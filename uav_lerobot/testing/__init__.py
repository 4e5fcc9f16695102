"""Test and offline-lab helpers: a loopback Hugging Face Hub server and a loopback-only client.

Import this package only after ``HF_*`` environment variables are set (``huggingface_hub`` reads
them at import time).
"""

from uav_lerobot.testing.hub import HubServer
from uav_lerobot.testing.network_guard import (
    NonLoopbackRequestError,
    install_loopback_only_client,
    is_loopback_url,
)

__all__ = [
    "HubServer",
    "NonLoopbackRequestError",
    "install_loopback_only_client",
    "is_loopback_url",
]
