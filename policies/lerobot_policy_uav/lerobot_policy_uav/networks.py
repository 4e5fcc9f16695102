"""The thesis's network, sized for a CPU: shared by ``uav_bc`` (actor) and ``uav_sac`` (actor and
twin critics).

Two image encoders (``--policy.encoder``), both trained from scratch on one-hot class maps:

- :class:`CNNEncoder` (``cnn``, the default): a patchify stem (kernel = stride) and 2x2
  stride-2 convs with ReLU, the final map flattened, then Linear + LayerNorm to
  ``feature_dim`` features; far cheaper than the ConvNeXt at equal batch on a CPU
  (``scripts/bench_sac.py``), and flattening keeps where things are in the map;
- :class:`ConvNeXtEncoder` (``convnext_gap``, the thesis's design): a compact ConvNeXt
  (patchify stem, stages of blocks with a 7x7 depthwise conv, channels-last LayerNorm, 4x
  inverted bottleneck and GELU, LayerNorm + 2x2 strided conv between stages, global average
  pool).

- :class:`UAVEncoder`: one image encoder per image input of the observation set, concatenated
  with the flattened 1-D inputs (depth line, one-hot semantic line, velocities), which pass
  through a linear projection to ``flat_features`` values first (a rank-``flat_features``
  factorisation of the MLPs' first layers on them: 448 -> 64 for O4 cuts the MLPs' cost by
  about half) unless ``flat_features=0``.
- :class:`UAVActor`: encoder + MLP (256-128, ReLU) + tanh-squashed Gaussian head, actions
  rescaled to the action box (forward [0, 1], yaw rate [-1, 1]).

- :class:`UAVBinnedActor`: the same encoder and MLP with a categorical head over a grid of
  actions (``uav_bc --policy.head=bins``, for experts whose choices are multimodal).
- :class:`UAVCritic`: ``uav_sac``'s twin critics: per critic an MLP (256-128) on
  ``[features, action]`` and a linear Q head (LayerNorm after each hidden layer optionally, as
  RLPD does for demo mixing), over features from an encoder of the same design: the critic's
  own (``uav_sac --policy.shared_encoder=false``) or the actor's (``true``, DrQ-v2 style).

Inputs are the canonical tensors of :func:`lerobot_policy_uav.observations.encode_observation`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from lerobot_policy_uav.clearance import CLEARANCE_KEY, check_clearance_sectors
from lerobot_policy_uav.observations import InputSpec, check_map_pool, input_specs, network_shape

#: Image encoders by ``--policy.encoder`` name (the first is the default).
ENCODERS = ("cnn", "convnext_gap")
#: What ``encoder_dims`` and ``map_pool`` are when not given, per encoder: the CNN reads the
#: 2x2-pooled map (32x32 -> 8x8 -> 4x4 at 32-64 channels, which fits an expert as well as the
#: full map does: ``lab/probe_map_pool.py``); the ConvNeXt is the thesis's, on the full map.
ENCODER_DEFAULTS: dict[str, dict[str, Any]] = {
    "cnn": {"encoder_dims": (32, 64), "map_pool": 2},
    "convnext_gap": {"encoder_dims": (16, 32, 64), "map_pool": 1},
}


def encoder_default(encoder: str, field: str) -> Any:
    """``field``'s value for ``encoder`` when none is given (:data:`ENCODER_DEFAULTS`)."""
    return ENCODER_DEFAULTS[encoder][field]


@dataclass(frozen=True)
class UAVNetworkSpec:
    """Everything that fixes the network's shape (and so its state dict). ``encoder_dims=()``
    and ``map_pool=None`` take the encoder's defaults (:data:`ENCODER_DEFAULTS`)."""

    observations: str = "O4"
    encoder: str = "cnn"
    feature_dim: int = 128
    encoder_dims: tuple[int, ...] = ()
    encoder_depths: tuple[int, ...] = (1, 1, 1)
    stem_stride: int = 4
    hidden_dims: tuple[int, ...] = (256, 128)
    flat_features: int = 64
    map_pool: int | None = None
    clearance_sectors: int = 0

    def __post_init__(self) -> None:
        input_specs(self.observations)  # validates the set name
        if self.encoder not in ENCODERS:
            raise ValueError(f"unknown encoder {self.encoder!r}: use one of {', '.join(ENCODERS)}")
        if not self.encoder_dims:
            object.__setattr__(self, "encoder_dims", encoder_default(self.encoder, "encoder_dims"))
        if self.map_pool is None:
            object.__setattr__(self, "map_pool", encoder_default(self.encoder, "map_pool"))
        check_map_pool(self.map_pool)
        check_clearance_sectors(self.clearance_sectors)
        if self.encoder == "convnext_gap" and len(self.encoder_dims) != len(self.encoder_depths):
            raise ValueError("convnext_gap needs encoder_dims and encoder_depths equally long")
        if not self.hidden_dims:
            raise ValueError("hidden_dims must not be empty")
        if self.flat_features < 0:
            raise ValueError(f"flat_features must be >= 0, got {self.flat_features}")


class ConvNeXtBlock(nn.Module):
    """Depthwise 7x7 conv -> LayerNorm -> Linear 4x -> GELU -> Linear, plus the residual.

    Works on channels-last ``(B, H, W, C)`` tensors: the permuted view the depthwise conv sees
    is NCHW in ``channels_last`` memory, so no layout copies are made (3x faster on a CPU)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.dwconv = nn.Conv2d(dim, dim, kernel_size=7, padding=3, groups=dim)
        self.norm = nn.LayerNorm(dim)
        self.pwconv1 = nn.Linear(dim, 4 * dim)
        self.pwconv2 = nn.Linear(4 * dim, dim)

    def forward(self, x: Tensor) -> Tensor:
        """``(B, H, W, C) -> (B, H, W, C)``."""
        y = self.dwconv(x.permute(0, 3, 1, 2)).permute(0, 2, 3, 1)
        return x + self.pwconv2(F.gelu(self.pwconv1(self.norm(y))))


class Downsample(nn.Module):
    """LayerNorm then a 2x2 stride-2 conv, channels-last in and out."""

    def __init__(self, in_dim: int, out_dim: int) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(in_dim)
        self.conv = nn.Conv2d(in_dim, out_dim, kernel_size=2, stride=2)

    def forward(self, x: Tensor) -> Tensor:
        """``(B, H, W, C_in) -> (B, H / 2, W / 2, C_out)``."""
        return self.conv(self.norm(x).permute(0, 3, 1, 2)).permute(0, 2, 3, 1)


class ConvNeXtEncoder(nn.Module):
    """A compact ConvNeXt: ``(B, in_channels, H, W)`` -> ``(B, feature_dim)``."""

    def __init__(
        self,
        in_channels: int,
        feature_dim: int,
        dims: Sequence[int],
        depths: Sequence[int],
        stem_stride: int = 4,
    ) -> None:
        super().__init__()
        self.stem = nn.Conv2d(in_channels, dims[0], kernel_size=stem_stride, stride=stem_stride)
        self.stem_norm = nn.LayerNorm(dims[0])
        stages: list[nn.Module] = []
        for i, (dim, depth) in enumerate(zip(dims, depths, strict=True)):
            layers: list[nn.Module] = [Downsample(dims[i - 1], dim)] if i > 0 else []
            layers += [ConvNeXtBlock(dim) for _ in range(depth)]
            stages.append(nn.Sequential(*layers))
        self.stages = nn.Sequential(*stages)
        self.head = nn.Sequential(nn.LayerNorm(dims[-1]), nn.Linear(dims[-1], feature_dim))

    def forward(self, x: Tensor) -> Tensor:
        """Patchify stem, stages (channels-last inside), global average pool, LayerNorm +
        Linear."""
        x = self.stem(x.contiguous(memory_format=torch.channels_last)).permute(0, 2, 3, 1)
        return self.head(self.stages(self.stem_norm(x)).mean(dim=(1, 2)))


class CNNEncoder(nn.Module):
    """A small convolutional encoder: ``(B, in_channels, H, W)`` -> ``(B, feature_dim)``.

    Patchify stem (``stem_stride`` x ``stem_stride``, stride ``stem_stride``) to ``dims[0]``
    channels, then one 2x2 stride-2 conv per further width, each followed by ReLU; the final
    map is flattened (where an obstacle lies stays in the features, unlike a global pool) and
    projected by Linear + LayerNorm. Runs in ``channels_last`` memory, which the CPU's
    convolution kernels prefer (about twice as fast as the default layout)."""

    def __init__(
        self,
        in_channels: int,
        feature_dim: int,
        dims: Sequence[int],
        image_shape: tuple[int, int],
        stem_stride: int = 4,
    ) -> None:
        super().__init__()
        self.stem = nn.Conv2d(in_channels, dims[0], kernel_size=stem_stride, stride=stem_stride)
        layers: list[nn.Module] = [nn.ReLU(inplace=True)]
        for in_dim, out_dim in zip(dims[:-1], dims[1:], strict=True):
            layers += [nn.Conv2d(in_dim, out_dim, 2, stride=2), nn.ReLU(inplace=True)]
        self.convs = nn.Sequential(*layers)
        height, width = (size // stem_stride for size in image_shape)
        for _ in dims[1:]:
            height, width = height // 2, width // 2
        if height < 1 or width < 1:
            raise ValueError(
                f"a {image_shape[0]}x{image_shape[1]} image is too small for stem stride "
                f"{stem_stride} and {len(dims) - 1} stride-2 convs"
            )
        self.head = nn.Sequential(
            nn.Linear(dims[-1] * height * width, feature_dim), nn.LayerNorm(feature_dim)
        )

    def forward(self, x: Tensor) -> Tensor:
        """Stem and convs (channels-last), flatten, Linear + LayerNorm."""
        x = self.convs(self.stem(x.contiguous(memory_format=torch.channels_last)))
        return self.head(x.flatten(1))


def image_encoder(spec: UAVNetworkSpec, image: InputSpec) -> nn.Module:
    """The encoder ``spec.encoder`` names, for one class-image input."""
    if spec.encoder == "cnn":
        return CNNEncoder(
            image.num_classes,
            spec.feature_dim,
            spec.encoder_dims,
            network_shape(image, spec.map_pool),
            spec.stem_stride,
        )
    return ConvNeXtEncoder(
        image.num_classes,
        spec.feature_dim,
        spec.encoder_dims,
        spec.encoder_depths,
        spec.stem_stride,
    )


def flat_input_dim(spec: UAVNetworkSpec) -> int:
    """Width of the flattened 1-D inputs of ``spec``'s observation set (with the clearance)."""
    own = sum(s.flat_dim for s in input_specs(spec.observations) if not s.is_image)
    return own + spec.clearance_sectors


def encoder_output_dim(spec: UAVNetworkSpec) -> int:
    """Width of :class:`UAVEncoder`'s output for ``spec`` (image features + 1-D part)."""
    images = sum(spec.feature_dim for s in input_specs(spec.observations) if s.is_image)
    return images + (spec.flat_features or flat_input_dim(spec))


def mlp(in_dim: int, hidden_dims: Sequence[int], layer_norm: bool = False) -> nn.Sequential:
    """``Linear -> [LayerNorm] -> ReLU`` for each width of ``hidden_dims`` (actor and critic
    trunks)."""
    layers: list[nn.Module] = []
    for width in hidden_dims:
        layers += [
            nn.Linear(in_dim, width),
            *([nn.LayerNorm(width)] if layer_norm else []),
            nn.ReLU(),
        ]
        in_dim = width
    return nn.Sequential(*layers)


class UAVEncoder(nn.Module):
    """Observation set -> one feature vector: image-encoder features of each class image, then
    the flattened 1-D inputs, in :func:`~lerobot_policy_uav.observations.input_specs` order,
    then the sector clearance when ``spec.clearance_sectors`` is set."""

    def __init__(self, spec: UAVNetworkSpec) -> None:
        super().__init__()
        self.spec = spec
        self.inputs: tuple[InputSpec, ...] = input_specs(spec.observations)
        self.images = nn.ModuleDict(
            {s.env_key: image_encoder(spec, s) for s in self.inputs if s.is_image}
        )
        self.flat = (
            nn.Linear(flat_input_dim(spec), spec.flat_features) if spec.flat_features else None
        )
        self.output_dim = encoder_output_dim(spec)

    @property
    def input_channels(self) -> dict[str, int]:
        """Channels of each image encoder's input, by dataset key (one-hot classes)."""
        return {s.dataset_key: s.num_classes for s in self.inputs if s.is_image}

    def forward(self, inputs: Mapping[str, Tensor]) -> Tensor:
        """``{dataset key: canonical tensor}`` -> ``(B, output_dim)``."""
        images = [self.images[s.env_key](inputs[s.dataset_key]) for s in self.inputs if s.is_image]
        flat = [inputs[s.dataset_key].flatten(1) for s in self.inputs if not s.is_image]
        if self.spec.clearance_sectors:
            flat.append(inputs[CLEARANCE_KEY])
        if self.flat is None:
            return torch.cat(images + flat, dim=1)
        return torch.cat([*images, self.flat(torch.cat(flat, dim=1))], dim=1)


class UAVActor(nn.Module):
    """Encoder + MLP + tanh-squashed Gaussian head over the action box ``[low, high]``."""

    def __init__(
        self,
        spec: UAVNetworkSpec,
        action_low: Sequence[float] = (0.0, -1.0),
        action_high: Sequence[float] = (1.0, 1.0),
        log_std_min: float = -5.0,
        log_std_max: float = 2.0,
    ) -> None:
        super().__init__()
        if len(action_low) != len(action_high):
            raise ValueError("action_low and action_high must have the same length")
        self.encoder = UAVEncoder(spec)
        self.trunk = mlp(self.encoder.output_dim, spec.hidden_dims)
        action_dim = len(action_low)
        self.mean = nn.Linear(spec.hidden_dims[-1], action_dim)
        self.log_std = nn.Linear(spec.hidden_dims[-1], action_dim)
        self.log_std_min, self.log_std_max = log_std_min, log_std_max
        low = torch.tensor(action_low, dtype=torch.float32)
        high = torch.tensor(action_high, dtype=torch.float32)
        self.register_buffer("action_center", (high + low) / 2, persistent=False)
        self.register_buffer("action_half_range", (high - low) / 2, persistent=False)

    def forward(self, inputs: Mapping[str, Tensor]) -> tuple[Tensor, Tensor]:
        """Pre-squash Gaussian ``(mean, log_std)``, each ``(B, action_dim)``; ``log_std`` is
        smoothly bounded to ``[log_std_min, log_std_max]``."""
        return self.gaussian(self.encoder(inputs))

    def gaussian(self, features: Tensor) -> tuple[Tensor, Tensor]:
        """:meth:`forward` from encoder features ``(B, encoder.output_dim)`` (so a SAC update
        can reuse features it already has)."""
        h = self.trunk(features)
        span = self.log_std_max - self.log_std_min
        log_std = self.log_std_min + 0.5 * span * (torch.tanh(self.log_std(h)) + 1.0)
        return self.mean(h), log_std

    def squash(self, u: Tensor) -> Tensor:
        """Pre-squash sample -> action in the box: ``center + half_range * tanh(u)``."""
        return self.action_center + self.action_half_range * torch.tanh(u)

    def deterministic(self, inputs: Mapping[str, Tensor]) -> Tensor:
        """The deterministic action ``squash(mean)``, ``(B, action_dim)``."""
        mean, _ = self(inputs)
        return self.squash(mean)

    def sample(
        self, inputs: Mapping[str, Tensor], generator: torch.Generator | None = None
    ) -> tuple[Tensor, Tensor]:
        """A reparameterised action sample and its log-density in the action box, ``(B,)``
        (Gaussian log-prob minus the tanh and rescaling Jacobians)."""
        action, log_prob, _ = self.sample_and_mean(inputs, generator)
        return action, log_prob

    def sample_and_mean(
        self, inputs: Mapping[str, Tensor], generator: torch.Generator | None = None
    ) -> tuple[Tensor, Tensor, Tensor]:
        """:meth:`sample`'s action and log-density plus :meth:`deterministic`'s action, from
        one forward pass."""
        return self.sample_and_mean_from_features(self.encoder(inputs), generator)

    def sample_and_mean_from_features(
        self, features: Tensor, generator: torch.Generator | None = None
    ) -> tuple[Tensor, Tensor, Tensor]:
        """:meth:`sample_and_mean` from encoder features (see :meth:`gaussian`)."""
        mean, log_std = self.gaussian(features)
        std = log_std.exp()
        noise = torch.randn(mean.shape, generator=generator, device=mean.device, dtype=mean.dtype)
        u = mean + std * noise
        gaussian = -0.5 * noise.pow(2) - log_std - 0.5 * math.log(2 * math.pi)
        # log(1 - tanh(u)^2), computed stably.
        log_dtanh = 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))
        log_prob = (gaussian - log_dtanh - self.action_half_range.log()).sum(dim=-1)
        return self.squash(u), log_prob, self.squash(mean)


class UAVBinnedActor(nn.Module):
    """Encoder + MLP + a categorical head over a grid of actions (``uav_bc --policy.head=bins``).

    The action box is cut into ``forward_bins x yaw_bins`` joint classes whose centres span it,
    bounds included (so "stop" and "full turn" are exact classes). A categorical head can hold
    several modes, e.g. "turn left" and "turn right" in the same state, where a regression head
    learns their mean ("go straight", or in a turn in place: hover). The deterministic action
    is the most likely class's centre.
    """

    def __init__(
        self,
        spec: UAVNetworkSpec,
        action_low: Sequence[float] = (0.0, -1.0),
        action_high: Sequence[float] = (1.0, 1.0),
        forward_bins: int = 5,
        yaw_bins: int = 9,
    ) -> None:
        super().__init__()
        if len(action_low) != 2 or len(action_high) != 2:
            raise ValueError("the binned head needs a 2-D action box (forward, yaw_rate)")
        if forward_bins < 2 or yaw_bins < 2:
            raise ValueError(f"need >= 2 bins per component, got {forward_bins} x {yaw_bins}")
        self.encoder = UAVEncoder(spec)
        self.trunk = mlp(self.encoder.output_dim, spec.hidden_dims)
        self.logits = nn.Linear(spec.hidden_dims[-1], forward_bins * yaw_bins)
        self.forward_bins, self.yaw_bins = forward_bins, yaw_bins
        # In float64 so that a centre meant to be 0 (stop, no turn) is exactly 0 in float32.
        forward = torch.linspace(action_low[0], action_high[0], forward_bins, dtype=torch.float64)
        yaw = torch.linspace(action_low[1], action_high[1], yaw_bins, dtype=torch.float64)
        grid = torch.stack(torch.meshgrid(forward, yaw, indexing="ij"), dim=-1).reshape(-1, 2)
        grid = grid.float()
        self.register_buffer("centres", grid, persistent=False)  # (classes, 2), forward-major
        self.register_buffer(
            "action_step",
            (grid[-1] - grid[0]) / torch.tensor([forward_bins - 1, yaw_bins - 1]),
            persistent=False,
        )

    def forward(self, inputs: Mapping[str, Tensor]) -> Tensor:
        """Class logits ``(B, forward_bins * yaw_bins)``, forward-major."""
        return self.logits(self.trunk(self.encoder(inputs)))

    def classes(self, actions: Tensor) -> Tensor:
        """``(B,)`` index of the class whose centre is nearest to each action ``(B, 2)``
        (clamped into the box)."""
        steps = ((actions - self.centres[0]) / self.action_step).round().long()
        f = steps[:, 0].clamp(0, self.forward_bins - 1)
        y = steps[:, 1].clamp(0, self.yaw_bins - 1)
        return f * self.yaw_bins + y

    def deterministic(self, inputs: Mapping[str, Tensor]) -> Tensor:
        """The most likely class's centre, ``(B, 2)``."""
        return self.centres[self(inputs).argmax(dim=-1)]

    def sample(
        self, inputs: Mapping[str, Tensor], generator: torch.Generator | None = None
    ) -> tuple[Tensor, Tensor]:
        """A class drawn from the head's distribution: its centre ``(B, 2)`` and its
        log-probability ``(B,)``."""
        log_p = F.log_softmax(self(inputs), dim=-1)
        index = torch.multinomial(log_p.exp(), 1, generator=generator).squeeze(-1)
        return self.centres[index], log_p.gather(1, index[:, None]).squeeze(-1)


class UAVCritic(nn.Module):
    """Twin (``num_critics``) Q functions over one encoder: ``Q_i(s, a)`` for each ``i``.

    The encoder is split from the heads so that a SAC update can encode a batch once and reuse
    the features (:meth:`q_values` on :meth:`encode`'s output). With ``own_encoder=False`` the
    critic is the Q heads alone and reads features from an encoder it does not own (the
    actor's, in ``uav_sac --policy.shared_encoder=true``)."""

    def __init__(
        self,
        spec: UAVNetworkSpec,
        action_dim: int = 2,
        num_critics: int = 2,
        layer_norm: bool = False,
        own_encoder: bool = True,
    ) -> None:
        super().__init__()
        if num_critics < 1:
            raise ValueError(f"num_critics must be >= 1, got {num_critics}")
        self.encoder = UAVEncoder(spec) if own_encoder else None
        in_dim = encoder_output_dim(spec) + action_dim
        self.heads = nn.ModuleList(
            nn.Sequential(
                mlp(in_dim, spec.hidden_dims, layer_norm), nn.Linear(spec.hidden_dims[-1], 1)
            )
            for _ in range(num_critics)
        )

    def encode(self, inputs: Mapping[str, Tensor]) -> Tensor:
        """``{dataset key: canonical tensor}`` -> ``(B, encoder.output_dim)`` features."""
        if self.encoder is None:
            raise RuntimeError("this critic reads features from a shared encoder: it has none")
        return self.encoder(inputs)

    def q_values(self, features: Tensor, action: Tensor) -> Tensor:
        """``(num_critics, B)`` Q values of ``action`` ``(B, action_dim)`` given the features."""
        x = torch.cat([features, action], dim=1)
        return torch.stack([head(x).squeeze(-1) for head in self.heads])

    def forward(self, inputs: Mapping[str, Tensor], action: Tensor) -> Tensor:
        """``(num_critics, B)`` Q values of ``action`` in the observations ``inputs``."""
        return self.q_values(self.encode(inputs), action)
