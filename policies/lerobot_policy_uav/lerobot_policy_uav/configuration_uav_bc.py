"""``uav_bc``: behaviour cloning of the exploration expert (``lerobot-train --policy.type=uav_bc``).

The thesis's BC stage: an L1 loss between the actor's deterministic action and the expert's,
lr 1e-4, batch 200, 2000 iterations, no scheduler. ``observations`` (``O1``..``O8``) picks the
inputs; see ``docs/bc_policy.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import FeatureType, NormalizationMode, PolicyFeature, PreTrainedConfig
from lerobot.optim import AdamConfig
from lerobot.utils.constants import ACTION

from lerobot_policy_uav.networks import UAVNetworkSpec
from lerobot_policy_uav.observations import (
    input_specs,
    normalised_feature_keys,
    sets_supported_by,
)
from uav_lerobot.envs.observations import OBSERVATION_SETS
from uav_lerobot.sim.spec import DEFAULT_CAMERA

HEADS = ("gaussian", "bins")


@PreTrainedConfig.register_subclass("uav_bc")
@dataclass
class UAVBCConfig(PreTrainedConfig):
    """Configuration of the ``uav_bc`` policy (every field is a ``--policy.<name>`` flag).

    ``input_features`` are filled from the dataset by ``lerobot-train`` and then narrowed to the
    observation set's keys by :meth:`validate_features`.
    """

    # Observation set: O1 map+depth line; O2 O1+velocities; O3 map+depth line+semantic image;
    # O4 map+depth line+semantic line (the thesis's best); O5 O3+velocities; O6 O4+velocities;
    # O7 O4+frontier guide, O8 O6+frontier guide (not the thesis's).
    observations: str = "O4"
    # Image encoder: cnn (patchify stem + 2x2 stride-2 convs, flattened; far cheaper on a CPU)
    # or convnext_gap (the thesis's ConvNeXt with global average pooling). docs/sac.md.
    encoder: str = "cnn"
    # The occupancy map enters the encoder cell by cell (1, the thesis's) or as the class
    # fractions of 2x2 blocks (2: a 32x32 input, a quarter of the size). Unset: the encoder's
    # default, 2 for cnn, 1 for convnext_gap.
    map_pool: int | None = None
    # Sectors of the occupancy map's clearance input: the distance to the nearest mapped
    # obstacle within 1.5 m in each of this many directions around the drone (0: no such
    # input; 16 is a 22.5-degree resolution). lerobot_policy_uav/clearance.py.
    clearance_sectors: int = 0
    # Features per image input out of its encoder.
    feature_dim: int = 128
    # Encoder widths: cnn, the stem's then one stride-2 conv's per further entry; convnext_gap,
    # one stage per entry with encoder_depths blocks each (cnn ignores encoder_depths). Empty:
    # the encoder's default, 32-64 for cnn, 16-32-64 for convnext_gap.
    encoder_dims: tuple[int, ...] = ()
    encoder_depths: tuple[int, ...] = (1, 1, 1)
    # Patchify stem: kernel = stride (at 4: the 32x32 pooled map -> 8x8, a full 64x64 -> 16x16).
    stem_stride: int = 4
    # Actor MLP widths.
    hidden_dims: tuple[int, ...] = (256, 128)
    # The 1-D inputs (depth line, one-hot semantic line, velocities) enter the MLPs through a
    # linear projection to this many values (0: concatenated as they are, the thesis's layout).
    flat_features: int = 64
    # Bounds of the pre-squash log-std of the Gaussian head.
    log_std_min: float = -5.0
    log_std_max: float = 2.0
    # Action box of the tanh head (forward in [0, 1], yaw rate in [-1, 1]). A forward low below
    # 0, e.g. [-0.3,-1.0], lets a regression loss reach a full stop (tanh never reaches its
    # bound); the env clips forward to [0, 1], so every output <= 0 stops (docs/dagger.md).
    action_low: tuple[float, ...] = (0.0, -1.0)
    action_high: tuple[float, ...] = (1.0, 1.0)
    # Depth-line scale: metres are divided by it (the sensor range).
    depth_max_m: float = DEFAULT_CAMERA.max_range
    # Added to the velocity std by the normaliser, so constant components (vz, wx, wy with the
    # ideal controller: std 0) stay finite.
    velocity_std_eps: float = 1e-2
    # select_action samples the tanh-Gaussian instead of returning tanh(mean).
    sample_actions: bool = False
    # BC loss: l1 (the thesis's eq. 5.1; fits a conditional median) or l2 (a conditional mean).
    loss: str = "l1"
    # Action head: gaussian (the thesis's tanh-Gaussian, trained with `loss`; the one uav_sac
    # fine-tunes) or bins (a categorical over forward_bins x yaw_bins joint classes spanning the
    # action box, trained with cross-entropy; it keeps both modes where the expert turns either
    # way, and acts with the most likely class). docs/bc_policy.md.
    head: str = "gaussian"
    forward_bins: int = 5
    yaw_bins: int = 9
    # Training preset (Adam, no scheduler).
    optimizer_lr: float = 1e-4
    optimizer_weight_decay: float = 0.0
    optimizer_grad_clip_norm: float = 10.0
    # LeRobot pushes to the Hub by default; a local BC run should not.
    push_to_hub: bool = False  # type: ignore[assignment]

    # Velocities: MEAN_STD (restricted to them by the normaliser); class maps and the depth line
    # have fixed encodings (processor_uav_bc); actions are already in the box (tanh head).
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,
            "STATE": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.IDENTITY,
        }
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.observations not in OBSERVATION_SETS:
            raise ValueError(
                f"--policy.observations={self.observations!r}: use one of "
                f"{', '.join(OBSERVATION_SETS)}"
            )
        if self.loss not in ("l1", "l2"):
            raise ValueError(f"--policy.loss must be l1 or l2, got {self.loss!r}")
        if self.head not in HEADS:
            raise ValueError(f"--policy.head must be one of {', '.join(HEADS)}, got {self.head!r}")
        if self.head == "bins" and min(self.forward_bins, self.yaw_bins) < 2:
            raise ValueError(
                "--policy.head=bins needs --policy.forward_bins and --policy.yaw_bins >= 2, got "
                f"{self.forward_bins} and {self.yaw_bins}"
            )
        if self.n_obs_steps != 1:
            raise ValueError(
                f"uav_bc uses one observation step, got n_obs_steps={self.n_obs_steps}"
            )
        # The encoder's defaults are written into the config, so config.json holds the network.
        spec = self.network_spec()  # validates the network shape fields
        self.encoder_dims, self.map_pool = spec.encoder_dims, spec.map_pool

    def network_spec(self) -> UAVNetworkSpec:
        """The network shape this config describes (shared with ``uav_sac``)."""
        return UAVNetworkSpec(
            observations=self.observations,
            encoder=self.encoder,
            feature_dim=self.feature_dim,
            encoder_dims=tuple(self.encoder_dims),
            encoder_depths=tuple(self.encoder_depths),
            stem_stride=self.stem_stride,
            hidden_dims=tuple(self.hidden_dims),
            flat_features=self.flat_features,
            map_pool=self.map_pool,
            clearance_sectors=self.clearance_sectors,
        )

    @property
    def normalised_keys(self) -> tuple[str, ...]:
        """Input features normalised with dataset mean/std (the velocities of O2/O5/O6)."""
        return normalised_feature_keys(self.observations)

    @property
    def observation_delta_indices(self) -> None:
        """One observation frame, no history."""
        return None

    @property
    def action_delta_indices(self) -> None:
        """One action per frame, no chunk."""
        return None

    @property
    def reward_delta_indices(self) -> None:
        """BC reads no reward."""
        return None

    def get_optimizer_preset(self) -> AdamConfig:
        """Adam at ``optimizer_lr`` (1e-4, the thesis's)."""
        return AdamConfig(
            lr=self.optimizer_lr,
            weight_decay=self.optimizer_weight_decay,
            grad_clip_norm=self.optimizer_grad_clip_norm,
        )

    def get_scheduler_preset(self) -> None:
        """Constant learning rate."""
        return None

    def validate_features(self) -> None:
        """Check that the features hold every input of ``observations`` and a 2-D ``action``,
        then narrow ``input_features`` to those inputs (``ValueError`` naming what is missing)."""
        features = dict(self.input_features or {})
        missing = []
        kept: dict[str, PolicyFeature] = {}
        for spec in input_specs(self.observations):
            key = next((k for k in (spec.dataset_key, spec.env_feature_key) if k in features), None)
            if key is None:
                missing.append(spec)
            else:
                kept[key] = features[key]
        if missing:
            usable = sets_supported_by(set(features))
            lines = "; ".join(f"'{s.dataset_key}' ({s.description})" for s in missing)
            raise ValueError(
                f"uav_bc --policy.observations={self.observations} "
                f"({' + '.join(OBSERVATION_SETS[self.observations])}) needs {lines}, which the "
                f"dataset lacks. It has: {', '.join(sorted(features)) or 'no input features'}. "
                + (
                    f"Sets it supports: {', '.join(usable)}."
                    if usable
                    else "No observation set fits it: record it with uav-record."
                )
            )
        action = (self.output_features or {}).get(ACTION)
        if action is None or action.type is not FeatureType.ACTION:
            raise ValueError("uav_bc needs an 'action' output feature (forward, yaw_rate)")
        if tuple(action.shape) != (len(self.action_low),):
            raise ValueError(
                f"uav_bc: 'action' has shape {tuple(action.shape)}, expected "
                f"({len(self.action_low)},) (forward, yaw_rate)"
            )
        self.input_features = kept
