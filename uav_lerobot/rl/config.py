"""``uav-finetune``'s configuration (draccus dataclasses: each field is a ``--section.field`` flag).

Two modes, with the thesis's defaults (section 5.3):

- fine-tuning a BC checkpoint (``--policy.path=DIR``): lr 1e-5, entropy coefficient from 0.01,
  replay buffer prefilled with 10k transitions of the BC policy;
- from scratch (``--from_scratch=true --observations=O4``): lr 3e-4, entropy coefficient from
  0.2, prefilled with uniformly random actions.

``--lr`` and ``--temperature_init`` override the mode's defaults. Batch 256, gamma 0.99, tau
0.005, buffer 500k transitions, target entropy -2 (minus the action dimension).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from uav_lerobot.envs.observations import OBSERVATION_SETS
from uav_lerobot.envs.registration import TIME_LIMIT_S
from uav_lerobot.experts.shield import ShieldConfig
from uav_lerobot.experts.shield_wrapper import SHIELD_PENALTY
from uav_lerobot.sim.spec import HULLS

FINETUNE_LR, FINETUNE_TEMPERATURE = 1e-5, 0.01
SCRATCH_LR, SCRATCH_TEMPERATURE = 3e-4, 0.2


@dataclass
class PolicySection:
    """The policy to start from."""

    # A uav_bc (or uav_sac) pretrained_model/ folder; required unless --from_scratch=true.
    path: str | None = None
    # Torch device of the networks and updates: cpu, cuda, cuda:N (the replay buffer stays in
    # host memory; batches go to the device through pinned memory).
    device: str = "cpu"
    # Image encoder of a new policy (from scratch): cnn (the default, ~10x cheaper updates) or
    # convnext_gap (the thesis's ConvNeXt); a checkpoint brings its own.
    encoder: str = "cnn"
    # A new policy's occupancy map input: 2x2-block class fractions (2) or cell by cell (1, the
    # thesis's); unset: the encoder's default (cnn 2, convnext_gap 1); a checkpoint brings its
    # own.
    map_pool: int | None = None
    # A new policy's sector-clearance input from the occupancy map (0: none; 16: the nearest
    # mapped obstacle within 1.5 m in each 22.5-degree sector); a checkpoint brings its own.
    clearance_sectors: int = 0
    # Width of the linear projection of a new policy's 1-D inputs (0: concatenated as they
    # are, the thesis's layout); a checkpoint brings its own.
    flat_features: int = 64
    # Critics reading the actor's encoder (DrQ-v2 layout: one encoder pass with backward per
    # update) instead of their own; for a new policy or a new critic on a uav_bc checkpoint.
    shared_encoder: bool = True
    # LayerNorm after each hidden layer of new Q heads (RLPD's recipe; unset: on with demo
    # mixing, --offline.repo_id, off otherwise).
    critic_layer_norm: bool | None = None
    # Keep the start checkpoint's encoder as it is: the replay buffer stores its features and
    # the updates train the MLP heads alone (the cheapest fine-tune; needs --policy.path).
    freeze_encoder: bool = False


def resolve_device(name: str) -> str:
    """``name`` if torch can use it here (``cpu``, ``cuda``, ``cuda:N``, ``mps``), else a
    ``ValueError`` that says what is there. Imports torch (call it after the CLI has set the
    OpenMP environment)."""
    kind, _, index = name.partition(":")
    if kind == "cpu" and not index:
        return name
    import torch

    if kind == "cuda":
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if count == 0:
            raise ValueError(f"--policy.device={name}: no CUDA GPU is visible on this machine")
        if index and (not index.isdigit() or int(index) >= count):
            raise ValueError(f"--policy.device={name}: this machine has {count} CUDA GPU(s)")
        return name
    if kind == "mps" and not index:
        if not torch.backends.mps.is_available():
            raise ValueError(f"--policy.device={name}: MPS is not available on this machine")
        return name
    raise ValueError(f"--policy.device={name!r}: use cpu, cuda, cuda:N or mps")


@dataclass
class EnvSection:
    """The training envs (random training spawns)."""

    # Comma-separated scenes; each reset picks one at random.
    scene: str = "train_1,train_2,train_3"
    # ideal | quadrotor
    controller: str = "ideal"
    # The drone's collision hull: box (the whole 0.55 x 0.55 x 0.10 m envelope) or cylinder
    # (the 0.55 m disc inscribed in it, no corners); training and periodic-evaluation envs.
    hull: str = "box"
    # Episode time limit (s of sim time).
    time_limit_s: float = TIME_LIMIT_S
    # Reward weight of the shield term: minus this times how far (L1) the shield moved the
    # policy's action (experts/shield_wrapper.py; only with --shield.margin).
    shield_weight: float = SHIELD_PENALTY
    # Potential-based shaping towards the nearest frontier (envs/frontier_shaping.py): each
    # reward gains gamma*phi(s') - phi(s), phi = -this x the drone's path length (m) to the
    # nearest frontier on its own map; the optimal policies stay the same. Training envs and
    # --offline demos (whose dataset must hold observation.frontier_guide); 0: off.
    frontier_shaping: float = 0.0
    # Parallel envs of the batched vector env.
    num_envs: int = 8
    # Worker processes besides this one (1 uses both cores of a 2-core machine).
    num_workers: int = 1
    # How long an idle worker polls for the next step before sleeping (short: the updates
    # need the core).
    spin_s: float = 0.0005


@dataclass
class OfflineSection:
    """Demo mixing (RLPD): half of each batch from an expert LeRobot dataset."""

    # Expert dataset id (e.g. local/thesis_expert); unset: no demo mixing.
    repo_id: str | None = None
    # Its directory (default $HF_LEROBOT_HOME/<repo_id>).
    root: str | None = None
    # Fraction of each batch drawn from the demos.
    ratio: float = 0.5
    # Weight of a behaviour-cloning term on the demo rows in the actor's loss (mean squared
    # error of its deterministic action; 0: pure SAC). Holds a BC actor near the expert while
    # the critic is young.
    bc_weight: float = 0.0
    # Updates over which that weight falls linearly to 0, so the anchor lets go as the critic
    # grows up (0: it stays at --offline.bc_weight).
    bc_decay_updates: int = 0


@dataclass
class EvalSection:
    """Periodic evaluation of the deterministic policy on held-out scenes."""

    # Held-out scene (not a training scene, not a test scene by default); comma-separated
    # for several, each flown from the same starts.
    scene: str = "gen:101"
    # Evaluation starts flown per scene: the same evenly spread ones as uav-eval --starts=N.
    starts: int = 4
    # Evaluate every this many env steps (0: never).
    freq: int = 50_000
    # Time limit of evaluation episodes (s).
    time_limit_s: float = TIME_LIMIT_S


@dataclass
class FinetuneConfig:
    """uav-finetune: SAC fine-tuning of a uav_bc checkpoint, or SAC from scratch.

    Writes uav_sac checkpoints (LeRobot pretrained_model/ format) to
    OUTPUT_DIR/checkpoints/{STEP,last}, learning curves to OUTPUT_DIR/curves.csv and
    curves.png, evaluations to OUTPUT_DIR/evaluations.csv. Dashes work too (--from-scratch).
    Example: uav-finetune --policy.path=outputs/train/uav_bc_O4/checkpoints/last/pretrained_model
    --steps=200000 --output_dir=outputs/finetune/bc_sac
    """

    policy: PolicySection = field(default_factory=PolicySection)
    env: EnvSection = field(default_factory=EnvSection)
    offline: OfflineSection = field(default_factory=OfflineSection)
    eval: EvalSection = field(default_factory=EvalSection)
    # The footprint shield, in training and in the periodic evaluation; the buffer stores the
    # policy's action, so the shield is part of the env the policy learns in. Evaluate with
    # the same --shield.* flags.
    shield: ShieldConfig = field(default_factory=ShieldConfig)
    # Train a new uav_sac policy instead of loading --policy.path.
    from_scratch: bool = False
    # Observation set of a new policy (from scratch); a checkpoint brings its own.
    observations: str = "O4"
    # Env steps to train for (all envs together), prefill included.
    steps: int = 1_000_000
    output_dir: str = "outputs/finetune"
    # Continue the run in --output_dir from its last checkpoint.
    resume: bool = False
    # Learning rate of actor, critics and temperature (default: 1e-5 fine-tuning, 3e-4 scratch).
    lr: float | None = None
    # The critics' and the temperature's own learning rates (default: --lr). A temperature at
    # lr 1e-5 barely moves in 1M env steps.
    critic_lr: float | None = None
    temperature_lr: float | None = None
    # Rewards are multiplied by this in the updates (the thesis's +150 / -100 terminal rewards
    # against 0.1 per new cell); curves.csv keeps the unscaled returns.
    reward_scale: float = 1.0
    # Initial entropy coefficient (default: 0.01 fine-tuning, 0.2 from scratch).
    temperature_init: float | None = None
    batch_size: int = 256
    gamma: float = 0.99
    # Steps per critic target: sum_k gamma^k r_{t+k} over n steps of the episode, then
    # gamma^n times the soft value of the observation n steps on (1: one-step SAC).
    n_step: int = 1
    tau: float = 0.005
    # Replay buffer capacity in transitions.
    buffer_size: int = 500_000
    # Transitions collected before the first update, by the start policy (BC) or at random.
    prefill: int = 10_000
    # Gradient updates per env step (all envs together): 0.25 is one update per 4 env steps,
    # 250k updates in 1M env steps (scripts/bench_sac.py projects the wall time; docs/sac.md).
    updates_per_step: float = 0.25
    # First updates that train the critics only (actor and temperature frozen), so a BC actor
    # does not follow a still-random critic (0: none; used when fine-tuning, not from scratch).
    critic_warmup_updates: int = 1000
    # Global gradient-norm clip of each optimiser step (0: none).
    grad_clip_norm: float = 0.0
    # Save a checkpoint every this many env steps (and at the end).
    save_freq: int = 50_000
    # Save the replay buffer with the last checkpoint (needed for an exact --resume).
    save_buffer: bool = True
    # Log a curves.csv row every this many env steps.
    log_freq: int = 5_000
    seed: int = 0
    # Torch intra-op threads for the updates.
    threads: int = 2
    # Network size of a new policy (from scratch): uav_bc's defaults (encoder_dims empty: the
    # encoder's own, cnn 32-64, convnext_gap 16-32-64).
    feature_dim: int = 128
    hidden_dims: tuple[int, ...] = (256, 128)
    encoder_dims: tuple[int, ...] = ()
    encoder_depths: tuple[int, ...] = (1, 1, 1)
    progress: bool = True

    def check_network_and_device(self) -> None:
        """``--policy.encoder`` names an encoder, ``--policy.map_pool`` is 1 or 2,
        ``--policy.clearance_sectors`` is 0 or >= 4 and ``--policy.device`` is there (imports the
        policy plugin and torch, so :func:`~uav_lerobot.rl.finetune.finetune` calls it first,
        before it writes anything, rather than the parser)."""
        from lerobot_policy_uav.clearance import check_clearance_sectors
        from lerobot_policy_uav.networks import ENCODERS
        from lerobot_policy_uav.observations import check_map_pool

        if self.policy.encoder not in ENCODERS:
            raise ValueError(
                f"--policy.encoder={self.policy.encoder!r}: use one of {', '.join(ENCODERS)}"
            )
        if self.policy.map_pool is not None:
            try:
                check_map_pool(self.policy.map_pool)
            except ValueError as e:
                raise ValueError(f"--policy.{e}") from None
        try:
            check_clearance_sectors(self.policy.clearance_sectors)
        except ValueError as e:
            raise ValueError(f"--policy.{e}") from None
        resolve_device(self.policy.device)

    def _check_env_scenes(self) -> None:
        """``--env.scene`` names some scenes and its ranges are well formed (the floors are
        loaded when the envs first reset on them)."""
        from uav_lerobot.scenes.catalog import scene_list

        if not scene_list(self.env.scene):
            raise ValueError("--env.scene is empty")

    def _check_eval_scenes(self) -> None:
        """Every periodic-evaluation scene exists and has ``--eval.starts`` fixed starts, so a
        bad name fails now rather than at the first evaluation."""
        from uav_lerobot.scenes.catalog import scene_info, scene_list

        if self.eval.starts <= 0:
            raise ValueError(f"--eval.starts must be > 0, got {self.eval.starts}")
        names = scene_list(self.eval.scene)
        if not names:
            raise ValueError("--eval.scene is empty (or set --eval.freq=0: no evaluation)")
        for name in names:
            available = scene_info(name).n_evaluation_starts
            if available < self.eval.starts:
                raise ValueError(
                    f"--eval.scene {name!r} has {available} evaluation starts, fewer than "
                    f"--eval.starts={self.eval.starts}"
                )

    def __post_init__(self) -> None:
        if not self.from_scratch and not self.policy.path and not self.resume:
            raise ValueError(
                "uav-finetune needs --policy.path=DIR (a uav_bc checkpoint's pretrained_model/) "
                "or --from_scratch=true"
            )
        if self.from_scratch and self.policy.path:
            raise ValueError("give either --policy.path or --from_scratch=true, not both")
        if self.observations not in OBSERVATION_SETS:
            raise ValueError(
                f"--observations={self.observations!r}: use one of {', '.join(OBSERVATION_SETS)}"
            )
        positive = {
            "steps": self.steps,
            "batch_size": self.batch_size,
            "buffer_size": self.buffer_size,
            "env.num_envs": self.env.num_envs,
            "save_freq": self.save_freq,
            "log_freq": self.log_freq,
        }
        for name, value in positive.items():
            if value <= 0:
                raise ValueError(f"--{name} must be > 0, got {value}")
        if self.env.hull not in HULLS:
            raise ValueError(f"--env.hull must be one of {', '.join(HULLS)}, got {self.env.hull!r}")
        if self.prefill < 0 or self.critic_warmup_updates < 0:
            raise ValueError("--prefill and --critic_warmup_updates must be >= 0")
        for name in ("lr", "critic_lr", "temperature_lr"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise ValueError(f"--{name} must be > 0, got {value}")
        if self.policy.flat_features < 0:
            raise ValueError(
                f"--policy.flat_features must be >= 0, got {self.policy.flat_features}"
            )
        if self.n_step < 1:
            raise ValueError(f"--n_step must be >= 1, got {self.n_step}")
        if not self.reward_scale > 0:
            raise ValueError(f"--reward_scale must be > 0, got {self.reward_scale}")
        if not self.updates_per_step > 0:
            raise ValueError(f"--updates_per_step must be > 0, got {self.updates_per_step}")
        if self.env.frontier_shaping < 0:
            raise ValueError(
                f"--env.frontier_shaping must be >= 0, got {self.env.frontier_shaping}"
            )
        if self.policy.freeze_encoder and self.from_scratch:
            raise ValueError(
                "--policy.freeze_encoder=true keeps a trained encoder: give --policy.path, "
                "not --from_scratch=true"
            )
        if self.policy.freeze_encoder and not self.policy.shared_encoder:
            raise ValueError(
                "--policy.freeze_encoder=true stores the actor's encoder features for the "
                "critics too: it needs --policy.shared_encoder=true"
            )
        if not self.env.shield_weight >= 0:
            raise ValueError(f"--env.shield_weight must be >= 0, got {self.env.shield_weight}")
        self._check_env_scenes()
        if self.eval.freq:
            self._check_eval_scenes()
        if not 0.0 < self.offline.ratio < 1.0:
            raise ValueError(f"--offline.ratio must be in (0, 1), got {self.offline.ratio}")
        if self.offline.bc_weight < 0:
            raise ValueError(f"--offline.bc_weight must be >= 0, got {self.offline.bc_weight}")
        if self.offline.bc_weight > 0 and not self.offline.repo_id:
            raise ValueError("--offline.bc_weight needs demonstrations: give --offline.repo_id")
        if self.offline.bc_decay_updates < 0:
            raise ValueError(
                f"--offline.bc_decay_updates must be >= 0, got {self.offline.bc_decay_updates}"
            )
        if not 0.0 < self.tau <= 1.0 or not 0.0 <= self.gamma < 1.0:
            raise ValueError("--tau must be in (0, 1] and --gamma in [0, 1)")

    @property
    def learning_rate(self) -> float:
        """``--lr`` or the mode's default."""
        if self.lr is not None:
            return self.lr
        return SCRATCH_LR if self.from_scratch else FINETUNE_LR

    def bc_weight_at(self, updates: int) -> float:
        """The BC anchor's weight after ``updates`` updates: ``--offline.bc_weight``, falling
        linearly to 0 over ``--offline.bc_decay_updates`` when that is set."""
        decay = self.offline.bc_decay_updates
        if decay <= 0:
            return self.offline.bc_weight
        return self.offline.bc_weight * max(0.0, 1.0 - updates / decay)

    @property
    def critic_layer_norm(self) -> bool:
        """``--policy.critic_layer_norm``, or on exactly when demos are mixed in."""
        if self.policy.critic_layer_norm is not None:
            return self.policy.critic_layer_norm
        return self.offline.repo_id is not None

    @property
    def initial_temperature(self) -> float:
        """``--temperature_init`` or the mode's default."""
        if self.temperature_init is not None:
            return self.temperature_init
        return SCRATCH_TEMPERATURE if self.from_scratch else FINETUNE_TEMPERATURE

    @property
    def output_path(self) -> Path:
        """``--output_dir`` as a path."""
        return Path(self.output_dir)
