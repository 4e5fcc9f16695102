"""The thesis's experiments on our scenes, staged, cached and resumable (``scripts/reproduce.py``).

Stages (each one's outputs live in ``OUTPUT/<stage>/``; a finished step is skipped when its
outputs exist, so an interrupted run continues where it stopped):

- ``data``: the expert recipe recorded with ``uav-record`` and augmented with ``uav-augment``;
- ``ablation``: BC (``lerobot-train --policy.type=uav_bc``) on ``--ablation_trajectories``
  trajectories for each observation set, evaluated by ``uav-eval`` (thesis Tables 7.1-7.3);
- ``trajectories``: BC (O4) on 5..30 trajectories (Tables 7.4-7.6);
- ``rl``: SAC from scratch and BC+SAC (from the O4 BC on all trajectories) at equal env steps
  with ``uav-finetune``, evaluated with the frontier expert as baseline (Tables 7.7-7.9), plus
  their learning curves side by side;
- ``shielded``: the project's best recipe (docs/results/bc_sac_shield), not the thesis's: the
  window-frontier pilot's trajectories (successful ones, flipped and noised, images dropped),
  L2 BC on them, then BC+SAC through the 0.1 m footprint shield with those demonstrations mixed
  into every batch and a BC term, and SAC from scratch in the same shielded envs at equal env
  steps; the BC start, BC+SAC (also on sampled actions) and SAC evaluated through the same
  shield, and the BC start and BC+SAC again through it with ``--shield.turn_steps``, then
  also ``--shield.held_turn``, then also ``--shield.turn_room`` (the README's best result),
  and both through the thresholds BC+SAC scores best with on validation floors
  (``lab/sweep_shield.py`` in two rounds, into ``OUTPUT/shielded/shield_sweep``);
- ``headline``: the unshielded recipe of docs/results/bc_sac_O7_clearance: the smooth-turn
  expert's flights (flipped, images dropped), BC on O7 with the sector clearance, BC+SAC with
  those flights mixed into every batch (RLPD), LayerNorm critics, a BC term that decays to zero
  and 3-step returns on the training floors and procedural families, and SAC from scratch on
  the same inputs at equal env steps; each run keeps its best periodic evaluation on the
  validation floors, and those checkpoints (labelled ``bc``, ``sac``, ``bc_sac``) are flown with
  no shield on the test floors, once ending at the goal and once going on past it for coverage,
  then copied into ``OUTPUT/headline/models``;
- ``report``: markdown tables next to the thesis's figures and bar charts, in ``OUTPUT/report``.

Every step is the real CLI a user would type (printed before it runs). ``stage_times.json``
records each stage's wall time, summed over the invocations that ran it (a stopped one
included). ``--preset=quick`` runs the same stages on the tiny scene in a
few minutes (what the test runs).

With ``--backend=ray`` each step is a Ray task (a :class:`~lab.jobs.Job`), and a stage's
independent steps (the ablation's trainings, then their evaluations; SAC and BC+SAC; the
shielded evaluations) are submitted together; the next step waits for them, the stages stay in
order, and the outputs are the local backend's (docs/scale_out.md).
"""

from __future__ import annotations

import contextlib
import json
import shutil
import signal
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import yaml

from lab.jobs import Job, driver_flags, on_backend, run_jobs
from lab.shield_sweep import (
    VALIDATION_SCENES,
    ShieldSetting,
    exact_text,
    read_best,
    shield_grid,
)
from uav_lerobot.data.features import DEPTH_KEY, SEMANTIC_KEY
from uav_lerobot.data.provenance import read_sidecar
from uav_lerobot.evaluation.journal import resume_flags
from uav_lerobot.ray_cluster import RayArgs, RayBackendError, check_backend

#: The network the committed results were trained with (the thesis's layout: a ConvNeXt with
#: average pooling on the full map, the 1-D inputs as they are, the critics with encoders of
#: their own), so a rerun reproduces them; uav_bc and uav-finetune default to the cheaper
#: shared CNN.
THESIS_NETWORK = (
    "--policy.encoder=convnext_gap",
    "--policy.map_pool=1",
    "--policy.flat_features=0",
)
BIN = Path(sys.executable).parent
#: The checkout whose ``datasets/`` holds the presets' recipe files (found from any working
#: directory).
REPO = Path(__file__).resolve().parents[1]
SWEEP_SCRIPT = REPO / "lab/sweep_shield.py"
STAGES = ("data", "ablation", "trajectories", "rl", "shielded", "headline", "report")
#: The families of procedural training floors beside train_1..3 (docs/scenes.md).
TRAINING_FAMILIES = (
    "gen:1000-1059,gen:narrow:1000-1049,gen:warren:1000-1049,gen:corridor:1000-1049,"
    "gen:hall:1000-1049"
)
#: The headline's policies, in the order they are flown, by their results.json labels.
HEADLINE_LABELS = ("bc", "sac", "bc_sac")
ROUND_SEP = ","


@dataclass
class ReproduceConfig:
    """scripts/reproduce.py: the thesis's BC ablations and SAC vs BC+SAC, staged and cached.

    Every stage's outputs go to OUTPUT_DIR/<stage>; rerunning skips what is finished.
    --preset=quick shrinks everything to the tiny scene (minutes); --preset=full is the thesis;
    --preset=laptop is the full protocol on 10 starts per test scene and 100k RL env steps.
    """

    output_dir: Path = Path("outputs/reproduce")
    # Comma-separated stages to run (data, ablation, trajectories, rl, shielded, headline,
    # report) or "all".
    stages: str = "all"
    # full: the thesis's protocol on test_A..C x 60 starts; laptop: the same on 10 starts per
    # scene and 100k RL env steps; quick: tiny settings for a smoke run.
    preset: str = "full"
    # Torch threads / eval workers (2 cores here); with --backend=ray, the CPUs an evaluation's
    # or uav-finetune's task asks for, and of a Ray started on this machine.
    workers: int = 2
    # Where the steps run: local (one after another) or ray (one Ray task each; a stage's
    # independent trainings and evaluations at once, on the cluster of --ray.address; the
    # output dir must be on a filesystem every node shares). The outputs are the same.
    backend: str = "local"
    ray: RayArgs = field(default_factory=RayArgs)
    # Seed of every training run (lerobot-train --seed, uav-finetune --seed), for a second
    # replicate in another --output_dir; unset: the tools' defaults (1000 and 0), which every
    # published result used. The recorded data do not depend on it.
    training_seed: int | None = None

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise ValueError(f"--preset must be one of {', '.join(PRESETS)}, got {self.preset!r}")
        unknown = set(self.stage_list) - set(STAGES)
        if unknown:
            raise ValueError(
                f"unknown stage(s) {', '.join(sorted(unknown))}: use {', '.join(STAGES)}"
            )
        check_backend(self.backend, self.ray)

    @property
    def stage_list(self) -> list[str]:
        """The stages to run, in pipeline order."""
        asked = STAGES if self.stages == "all" else tuple(s.strip() for s in self.stages.split(","))
        return [s for s in STAGES if s in asked] + [s for s in asked if s not in STAGES]


@dataclass(frozen=True)
class ShieldedRecipe:
    """The sizes of the ``shielded`` stage (docs/results/bc_sac_shield, run 3)."""

    recipe: dict | str  # the window-frontier pilot's recording recipe
    bc_steps: int  # L2 BC, lr 1e-3, batch ``Preset.bc_batch``
    rl_steps: int
    rl_prefill: int
    critic_warmup_updates: int
    train_time_limit_s: float  # training and periodic-evaluation episodes
    eval_freq: int  # periodic evaluation (and checkpoint) every this many env steps
    eval_starts: int  # starts of the periodic evaluation
    shield_margin: float = 0.1
    shield_weight: float = 0.5
    bc_weight: float = 10.0
    lr: float = 3e-5
    turn_steps: int = 12  # the second set of evaluations: escape turns go on (--shield.turn_steps)
    held_turn: float = 0.15  # the third set: slow kept turns count as held (--shield.held_turn)
    turn_room: float = 0.0  # the fourth set: moves keep room to turn in place (--shield.turn_room)
    # The thresholds chosen for the final BC+SAC policy on validation floors
    # (lab/sweep_shield.py, time limit ``Preset.time_limit_s``): held turn x room to turn
    # at ``turn_steps``, then the winner's held turn and room at each of ``sweep_turn_steps``.
    validation_scenes: str = ",".join(VALIDATION_SCENES)
    validation_starts: int = 5
    sweep_held_turns: str = "0,0.15,0.3"
    sweep_turn_rooms: str = "off,0,0.05"  # off: no room rule
    sweep_turn_steps: str = "0,6,12,24"


@dataclass(frozen=True)
class HeadlineRecipe:
    """The sizes of the ``headline`` stage (docs/results/bc_sac_O7_clearance)."""

    recipe: dict | str  # the smooth-turn expert's recording recipe
    train_scenes: str
    validation_scene: str  # the periodic evaluation that picks each run's checkpoint
    validation_starts: int
    bc_steps: int = 4000  # L1 BC at batch ``Preset.bc_batch``
    rl_steps: int = 400_000
    eval_freq: int = 50_000  # periodic evaluation (and checkpoint) every this many env steps
    observations: str = "O7"
    clearance_sectors: int = 16
    bc_weight: float = 1.0
    bc_decay_updates: int = 50_000
    lr: float = 1e-4  # BC+SAC's actor; SAC from scratch keeps uav-finetune's 3e-4
    critic_lr: float = 3e-4
    temperature_init: float = 0.05  # BC+SAC's; SAC from scratch keeps the thesis's 0.2
    n_step: int = 3
    updates_per_step: float = 0.25
    prefill: int = 10_000
    critic_warmup_updates: int = 1000


@dataclass(frozen=True)
class Preset:
    """The sizes of one reproduction."""

    recipe: dict | str
    bc_steps: int
    bc_batch: int
    observation_sets: tuple[str, ...]
    ablation_trajectories: int
    trajectory_counts: tuple[int, ...]
    rl_steps: int
    rl_prefill: int
    rl_updates_per_step: float
    train_scenes: str
    eval_scenes: str
    eval_starts: int | None  # None: every start
    time_limit_s: float
    noise_copies: int
    heldout_scene: str  # uav-finetune's periodic evaluation scene
    shielded: ShieldedRecipe
    headline: HeadlineRecipe


_FULL = Preset(
    recipe=str(REPO / "datasets/thesis_expert.yaml"),
    bc_steps=2000,
    bc_batch=200,
    observation_sets=("O1", "O2", "O3", "O4", "O5", "O6"),
    ablation_trajectories=20,
    trajectory_counts=(5, 10, 15, 20, 25, 30),
    rl_steps=1_000_000,
    rl_prefill=10_000,
    rl_updates_per_step=0.02,
    train_scenes="train_1,train_2,train_3",
    eval_scenes="test_A,test_B,test_C",
    eval_starts=None,
    time_limit_s=1500.0,
    noise_copies=1,
    heldout_scene="gen:101",
    shielded=ShieldedRecipe(
        recipe=str(REPO / "datasets/thesis_window.yaml"),
        bc_steps=12_000,
        rl_steps=300_000,
        rl_prefill=10_000,
        critic_warmup_updates=2000,
        train_time_limit_s=600.0,
        eval_freq=50_000,
        eval_starts=4,
    ),
    headline=HeadlineRecipe(
        recipe=str(REPO / "datasets/smooth_expert.yaml"),
        train_scenes=f"train_1,train_2,train_3,{TRAINING_FAMILIES}",
        validation_scene=",".join(VALIDATION_SCENES),
        validation_starts=1,
    ),
)

PRESETS: dict[str, Preset] = {
    "full": _FULL,
    # The full protocol, evaluated on 10 of the 60 starts per test scene and with a tenth of the
    # RL env steps: what a 2-core laptop runs in hours rather than days.
    "laptop": replace(_FULL, eval_starts=10, rl_steps=100_000),
    "quick": Preset(
        recipe={
            "description": "reproduce.py --preset=quick: two short frontier flights in tiny",
            "entries": [
                {
                    "scene": "tiny",
                    "expert": "frontier",
                    "episodes": 2,
                    "seed": 0,
                    "time_limit_s": 60,
                },
            ],
        },
        bc_steps=10,
        bc_batch=16,
        observation_sets=("O1", "O4"),
        ablation_trajectories=2,
        trajectory_counts=(1, 2),
        rl_steps=400,
        rl_prefill=200,
        rl_updates_per_step=0.05,
        train_scenes="tiny",
        eval_scenes="tiny",
        eval_starts=1,
        time_limit_s=10.0,
        noise_copies=0,
        heldout_scene="tiny",
        shielded=ShieldedRecipe(
            recipe={
                "description": "reproduce.py --preset=quick: two window-pilot flights in tiny",
                "entries": [
                    {
                        "scene": "tiny",
                        "expert": "window_frontier",
                        "episodes": 2,
                        "seed": 0,
                        "time_limit_s": 60,
                    },
                ],
            },
            bc_steps=10,
            rl_steps=400,
            rl_prefill=200,
            critic_warmup_updates=2,
            train_time_limit_s=10.0,
            eval_freq=400,
            eval_starts=1,
            validation_scenes="tiny",
            validation_starts=1,
            sweep_held_turns="0.15",
            sweep_turn_rooms="off,0",
            sweep_turn_steps="0,12",
        ),
        headline=HeadlineRecipe(
            recipe={
                "description": "reproduce.py --preset=quick: two smooth-expert flights in tiny",
                "entries": [
                    {
                        "scene": "tiny",
                        "expert": "smooth",
                        "episodes": 2,
                        "seed": 0,
                        "time_limit_s": 60,
                    },
                ],
            },
            train_scenes="tiny",
            validation_scene="tiny",
            validation_starts=1,
            bc_steps=10,
            rl_steps=400,
            eval_freq=200,
            clearance_sectors=8,
            bc_decay_updates=10,
            prefill=200,
            critic_warmup_updates=2,
        ),
    ),
}


class Reproduction:
    """The stages of one reproduction into ``cfg.output_dir``."""

    def __init__(self, cfg: ReproduceConfig) -> None:
        self.cfg = cfg
        self.preset = PRESETS[cfg.preset]
        self.out = cfg.output_dir.resolve()
        self.data_dir = self.out / "data"
        self.expert_root = self.data_dir / "expert"
        self.augmented_root = self.data_dir / "expert_aug"
        self._batch: list[Job] | None = None

    def submit(self, job: Job) -> None:
        """Run ``job`` unless its marker exists; inside :meth:`together`, at the end of it."""
        if self._batch is None:
            run_jobs([job], self.cfg.backend)
        else:
            self._batch.append(job)

    @contextlib.contextmanager
    def together(self) -> Iterator[None]:
        """The jobs submitted in the block are independent: run them when it ends, in that
        order on the local backend, all at once on Ray."""
        self._batch = []
        try:
            yield
            batch = self._batch
        finally:
            self._batch = None
        run_jobs(batch, self.cfg.backend)

    # ------------------------------------------------------------------ data
    def data(self) -> None:
        """Record the expert recipe and augment it."""
        self.record_and_augment(self.preset.recipe, self.expert_root, self.augmented_root)

    def record_and_augment(
        self,
        recipe: dict | str,
        root: Path,
        augmented_root: Path,
        *augment_flags: str,
        noise_copies: int | None = None,
    ) -> None:
        """``uav-record`` a recipe into ``root`` (a dict is written next to it as YAML), then
        ``uav-augment`` it (flip, plus ``noise_copies`` action-noise copies, default the
        preset's) into ``augmented_root``.
        The repo ids are ``local/<folder name>``; markers and log (``log.txt``) go beside them,
        so each recording needs its own parent folder."""
        d = root.parent
        if isinstance(recipe, dict):
            d.mkdir(parents=True, exist_ok=True)
            (d / "recipe.yaml").write_text(yaml.safe_dump(recipe, sort_keys=False))
            recipe = str(d / "recipe.yaml")
        record = [
            BIN / "uav-record",
            f"--recipe={recipe}",
            f"--repo-id=local/{root.name}",
            f"--root={root}",
            "--progress=false",
            "--resume=true",
        ]
        self.submit(Job.of(record, d / "log.txt", d / ".recorded"))
        copies = self.preset.noise_copies if noise_copies is None else noise_copies
        noise = ["--action-noise=0.05", f"--noise-copies={copies}"] if copies else []
        augment = [
            BIN / "uav-augment",
            f"--repo-id=local/{root.name}",
            f"--root={root}",
            f"--out-repo-id=local/{augmented_root.name}",
            f"--out-root={augmented_root}",
            "--flip=true",
            *noise,
            *augment_flags,
            "--progress=false",
            "--resume=true",
        ]
        self.submit(Job.of(augment, d / "log.txt", d / ".augmented"))

    def trajectory_subset(self, count: int) -> list[int]:
        """Augmented-dataset episodes derived from the first ``count`` expert trajectories,
        taken round-robin over the training scenes (so 5 trajectories span every scene)."""
        source = read_sidecar(self.expert_root)
        by_scene: dict[str, list[int]] = {}
        for episode in sorted(source):
            by_scene.setdefault(source[episode]["scene"], []).append(episode)
        order = [
            eps[i]
            for i in range(max(map(len, by_scene.values())))
            for eps in by_scene.values()
            if i < len(eps)
        ]
        if count > len(order):
            raise ValueError(f"{count} trajectories asked, the recipe recorded {len(order)}")
        chosen = set(order[:count])
        augmented = read_sidecar(self.augmented_root)
        return sorted(e for e, rec in augmented.items() if rec["source_episode"] in chosen)

    # ------------------------------------------------------------------ BC
    def bc_run(self, observations: str, trajectories: int) -> Path:
        """Folder of the BC run (set, trajectory count): shared by every stage that needs it
        (the ablation's O4 run is the trajectory study's run at the same count)."""
        return self.out / "bc" / f"{observations}_n{trajectories:02d}"

    @property
    def seed_flags(self) -> list[str]:
        """``--seed`` for the training tools when ``--training_seed`` is set."""
        seed = self.cfg.training_seed
        return [] if seed is None else [f"--seed={seed}"]

    def train_bc(self, observations: str, trajectories: int) -> Path:
        """``lerobot-train`` uav_bc on a trajectory subset; its ``pretrained_model/``."""
        episodes = self.trajectory_subset(trajectories)
        return self.lerobot_train(
            self.bc_run(observations, trajectories),
            [
                f"--policy.observations={observations}",
                "--dataset.repo_id=local/expert_aug",
                f"--dataset.root={self.augmented_root}",
                f"--dataset.episodes=[{','.join(map(str, episodes))}]",
            ],
            self.preset.bc_steps,
            saves=1,
        )

    def lerobot_train(
        self,
        out: Path,
        flags: Sequence[str],
        steps: int,
        saves: int,
        network: Sequence[str] = THESIS_NETWORK,
    ) -> Path:
        """``lerobot-train --policy.type=uav_bc`` with ``network`` and ``flags`` into
        ``out/train``, saving ``saves`` checkpoints; resumed from the last one if a run was cut
        off. Its last ``pretrained_model/``."""
        p = self.preset
        last = out / "train/checkpoints/last/pretrained_model"
        fresh = [
            "--policy.type=uav_bc",
            *network,
            *flags,
            "--dataset.use_imagenet_stats=false",
            f"--batch_size={p.bc_batch}",
            "--policy.device=cpu",
            "--policy.push_to_hub=false",
            "--env_eval_freq=0",
            "--wandb.enable=false",
            f"--num_workers={self.cfg.workers}",
            f"--log_freq={max(steps // 20, 1)}",
            f"--save_freq={max(steps // saves, 1)}",
            f"--output_dir={out / 'train'}",
            *self.seed_flags,
        ]
        resume = [f"--config_path={last / 'train_config.json'}", "--resume=true"]
        marker = out / ".trained"
        if not marker.exists() and not last.exists():  # cut off before its first checkpoint
            shutil.rmtree(out / "train", ignore_errors=True)  # start again
        args = resume if last.exists() else fresh
        train = [BIN / "lerobot-train", *args, f"--steps={steps}"]
        self.submit(Job.of(train, out / "log.txt", marker))
        return last

    def evaluate(self, out: Path, policy_flags: Sequence[str]) -> Path:
        """``uav-eval`` on the test scenes into ``out``, going on from the episodes of a run
        that was cut off; its ``results.json``."""
        p = self.preset
        starts = [] if p.eval_starts is None else [f"--starts={p.eval_starts}"]
        evaluate = [
            BIN / "uav-eval",
            *policy_flags,
            f"--scene={p.eval_scenes}",
            *starts,
            f"--time_limit_s={p.time_limit_s}",
            f"--workers={self.cfg.workers}",
            "--progress=false",
            *resume_flags(out),
            f"--output_dir={out}",
        ]
        marker = out / ".evaluated"
        self.submit(Job.of(evaluate, out.parent / "log.txt", marker, cpus=self.cfg.workers))
        return out / "results.json"

    def bcs(self, runs: Sequence[tuple[str, int]]) -> None:
        """Train (or reuse) the BC runs (observation set, trajectory count), then evaluate
        them (each set of jobs together)."""
        with self.together():
            models = [self.train_bc(obs, n) for obs, n in runs]
        with self.together():
            for (obs, n), model in zip(runs, models, strict=True):
                self.evaluate(self.bc_run(obs, n) / "eval", [f"--policy.path={model}"])

    def ablation(self) -> None:
        """BC per observation set on ``ablation_trajectories`` trajectories, evaluated."""
        n = self.preset.ablation_trajectories
        self.bcs([(obs, n) for obs in self.preset.observation_sets])

    def trajectories(self) -> None:
        """BC (O4) per trajectory count, evaluated."""
        self.bcs([("O4", count) for count in self.preset.trajectory_counts])

    # ------------------------------------------------------------------ RL
    def finetune(
        self,
        out: Path,
        flags: Sequence[str],
        network: Sequence[str] = (*THESIS_NETWORK, "--policy.shared_encoder=false"),
        scenes: tuple[str, str] | None = None,
        updates_per_step: float | None = None,
    ) -> Path:
        """``uav-finetune`` with ``network`` and ``flags`` into ``out/run`` on ``scenes``
        (training, periodic evaluation; default: the preset's training scenes and held-out
        scene) at ``updates_per_step`` (default: the preset's), resumed if it was cut off; its
        last ``pretrained_model/``."""
        p = self.preset
        train_scenes, eval_scene = scenes or (p.train_scenes, p.heldout_scene)
        ratio = p.rl_updates_per_step if updates_per_step is None else updates_per_step
        finetune = [
            BIN / "uav-finetune",
            *network,
            *flags,
            f"--env.scene={train_scenes}",
            f"--updates_per_step={ratio}",
            f"--eval.scene={eval_scene}",
            f"--threads={self.cfg.workers}",
            "--progress=false",
            f"--output_dir={out / 'run'}",
            *self.seed_flags,
            *(["--resume=true"] if (out / "run/checkpoints/last").exists() else []),
        ]
        self.submit(Job.of(finetune, out / "log.txt", out / ".trained", cpus=self.cfg.workers))
        return out / "run/checkpoints/last/pretrained_model"

    def rl(self) -> None:
        """SAC from scratch and BC+SAC at equal env steps, the frontier baseline, the curves."""
        p = self.preset
        bc = self.train_bc("O4", self._all_trajectories())
        thesis = [
            f"--steps={p.rl_steps}",
            f"--prefill={p.rl_prefill}",
            f"--env.time_limit_s={p.time_limit_s}",
            f"--eval.time_limit_s={p.time_limit_s}",
            f"--save_freq={max(p.rl_steps // 10, 1)}",
            f"--log_freq={max(p.rl_steps // 50, 1)}",
            f"--eval.freq={max(p.rl_steps // 10, 1)}",
        ]
        rl = self.out / "rl"
        with self.together():
            sac = self.finetune(rl / "sac", ["--from_scratch=true", "--observations=O4", *thesis])
            bc_sac = self.finetune(rl / "bc_sac", [f"--policy.path={bc}", *thesis])
        self.evaluate(
            rl / "eval",
            [
                "--policy=frontier",
                f"--policy.path={bc}",
                f"--policy.path={sac}",
                f"--policy.path={bc_sac}",
            ],
        )
        from lab.report import write_learning_curves

        write_learning_curves(
            {"SAC": rl / "sac/run/curves.csv", "BC+SAC": rl / "bc_sac/run/curves.csv"},
            rl / "learning_curves.png",
        )

    # ------------------------------------------------------------------ shielded
    def shielded(self) -> None:
        """The project's best recipe: L2 BC on the window pilot's flights, then BC+SAC through
        the footprint shield with those flights as demonstrations; SAC from scratch through the
        same shield at equal env steps as the baseline; all three evaluated through it."""
        r = self.preset.shielded
        out = self.out / "shielded"
        data = out / "data"
        successful = "--successful-only=true"  # the thesis's demonstrations all reach the goal
        self.record_and_augment(r.recipe, data / "window", data / "window_aug", successful)
        demos = self.drop_images(data / "window_aug", data / "window_O4")
        bc = self.lerobot_train(
            out / "bc",
            [
                "--policy.observations=O4",
                "--policy.loss=l2",
                "--policy.optimizer_lr=1e-3",
                f"--dataset.repo_id=local/{demos.name}",
                f"--dataset.root={demos}",
            ],
            r.bc_steps,
            saves=4,
        )
        shielded_env = [
            f"--shield.margin={r.shield_margin}",
            f"--env.shield_weight={r.shield_weight}",
            f"--env.time_limit_s={r.train_time_limit_s}",
            f"--eval.time_limit_s={r.train_time_limit_s}",
            f"--eval.starts={r.eval_starts}",
            f"--eval.freq={r.eval_freq}",
            f"--steps={r.rl_steps}",
            f"--prefill={r.rl_prefill}",
            f"--save_freq={r.eval_freq}",
            "--save_buffer=false",
            f"--log_freq={max(r.rl_steps // 30, 1)}",
        ]
        bc_sac = self.finetune(
            out / "bc_sac",
            [
                *_from_bc_with_demos(bc, demos, r.bc_weight),
                f"--lr={r.lr}",
                f"--critic_warmup_updates={r.critic_warmup_updates}",
                *shielded_env,
            ],
        )
        shield = [f"--shield.margin={r.shield_margin}"]
        turning = [*shield, f"--shield.turn_steps={r.turn_steps}"]
        held = [*turning, f"--shield.held_turn={r.held_turn}"]
        room = [*held, f"--shield.turn_room={r.turn_room}"]
        # The README's best result first, so that a run cut off after it has it: the shield
        # that also keeps room to turn in place, refusing the creeps that end beside a door
        # frame with no straight move left.
        with self.together():
            self.evaluate(out / "eval_bc_sac_turn_room", [f"--policy.path={bc_sac}", *room])
            self.evaluate(out / "eval_bc_turn_room", [f"--policy.path={bc}", *room])
        # The same two through the thresholds BC+SAC scores best with on validation floors
        # (chosen on floors nothing else uses, so these test numbers are not optimistic),
        chosen = self.choose_shield(bc_sac, out / "shield_sweep").eval_flags()
        with self.together():
            self.evaluate(out / "eval_bc_sac_validated", [f"--policy.path={bc_sac}", *chosen])
            self.evaluate(out / "eval_bc_validated", [f"--policy.path={bc}", *chosen])
            # How it got there: the memoryless shield,
            self.evaluate(out / "eval_bc_sac", [f"--policy.path={bc_sac}", *shield])
            self.evaluate(out / "eval_bc", [f"--policy.path={bc}", *shield])
            # the same BC+SAC policy on sampled actions (a deterministic memoryless policy that
            # the shield holds against a wall sees the same state again and repeats itself),
            sampled = [f"--policy.path={bc_sac}", *shield, "--sample-actions=true"]
            self.evaluate(out / "eval_bc_sac_sampled", sampled)
            # the shield whose escape turns go on until a straight move is accepted
            # (memoryless, a policy that turns back into the corner sits there for good),
            self.evaluate(out / "eval_bc_sac_turn", [f"--policy.path={bc_sac}", *turning])
            self.evaluate(out / "eval_bc_turn", [f"--policy.path={bc}", *turning])
            # and the one that also tries its escape when the guard leaves only a slow turn (a
            # policy pushing into a wall with a small turn of alternating sign rocks there).
            self.evaluate(out / "eval_bc_sac_turn_held", [f"--policy.path={bc_sac}", *held])
            self.evaluate(out / "eval_bc_turn_held", [f"--policy.path={bc}", *held])
            # The thesis's baseline in the same shielded envs, at equal env steps: SAC from
            # scratch with its own defaults (lr 3e-4, random prefill), no demonstrations.
            sac = self.finetune(
                out / "sac", ["--from_scratch=true", "--observations=O4", *shielded_env]
            )
        self.evaluate(out / "eval_sac", [f"--policy.path={sac}", *shield])
        from lab.report import write_learning_curves

        write_learning_curves(
            {
                "SAC through the shield": out / "sac/run/curves.csv",
                "BC+SAC through the shield": out / "bc_sac/run/curves.csv",
            },
            out / "learning_curves.png",
        )

    # ------------------------------------------------------------------ headline
    def headline(self) -> None:
        """The unshielded recipe: BC on the smooth expert's flights (O7 + sector clearance),
        BC+SAC from it with those flights as demonstrations, SAC from scratch on the same inputs
        at equal env steps; each run's best validation checkpoint flown on the test floors with
        no shield (to the goal, then past it), and copied into ``OUTPUT/headline/models``."""
        r = self.preset.headline
        out = self.out / "headline"
        data = out / "data"
        # Flipped only: the smooth expert's labels are what BC is to fit (docs/smooth_expert.md).
        self.record_and_augment(r.recipe, data / "smooth", data / "smooth_aug", noise_copies=0)
        demos = self.drop_images(data / "smooth_aug", data / "smooth_lines")
        bc = self.lerobot_train(
            out / "bc",
            [
                f"--policy.observations={r.observations}",
                f"--policy.clearance_sectors={r.clearance_sectors}",
                f"--dataset.repo_id=local/{demos.name}",
                f"--dataset.root={demos}",
            ],
            r.bc_steps,
            saves=1,
            network=(),  # uav_bc's default network
        )
        common = [
            f"--steps={r.rl_steps}",
            f"--env.time_limit_s={self.preset.time_limit_s}",
            f"--eval.time_limit_s={self.preset.time_limit_s}",
            f"--prefill={r.prefill}",
            f"--n_step={r.n_step}",
            "--policy.critic_layer_norm=true",
            f"--eval.starts={r.validation_starts}",
            f"--eval.freq={r.eval_freq}",
            f"--save_freq={r.eval_freq}",  # each with the replay buffer, so a resume keeps it
            f"--log_freq={max(r.rl_steps // 100, 1)}",
        ]
        scenes = (r.train_scenes, r.validation_scene)
        with self.together():
            bc_sac = self.finetune(
                out / "bc_sac",
                [
                    *_from_bc_with_demos(bc, demos, r.bc_weight),
                    f"--offline.bc_decay_updates={r.bc_decay_updates}",
                    f"--lr={r.lr}",
                    f"--critic_lr={r.critic_lr}",
                    f"--temperature_init={r.temperature_init}",
                    f"--critic_warmup_updates={r.critic_warmup_updates}",
                    *common,
                ],
                network=(),
                scenes=scenes,
                updates_per_step=r.updates_per_step,
            )
            sac = self.finetune(
                out / "sac",
                [
                    "--from_scratch=true",
                    f"--observations={r.observations}",
                    f"--policy.clearance_sectors={r.clearance_sectors}",
                    *common,
                ],
                network=(),
                scenes=scenes,
                updates_per_step=r.updates_per_step,
            )
        # Each run's checkpoint with the best periodic evaluation on the validation floors.
        models = dict(zip(HEADLINE_LABELS, (bc, best_of(sac), best_of(bc_sac)), strict=True))
        flown = ["--policy=frontier,smooth"]
        for label, model in models.items():
            flown += [f"--policy.path={model}", f"--label={label}"]
        with self.together():
            self.evaluate(out / "eval", flown)
            self.evaluate(out / "eval_past_goal", [*flown, "--continue_past_goal=true"])
        copy_models(models, out / "models")

    def choose_shield(self, policy: Path, out: Path) -> ShieldSetting:
        """The shield's thresholds for ``policy``, chosen on the validation floors by
        ``lab/sweep_shield.py`` in two rounds: held turn x room to turn at the recipe's
        turn steps into ``out/held_room``, then the winner's held turn and room at each of
        ``sweep_turn_steps`` into ``out/turn_steps`` (the first round's winner is copied there,
        not flown again)."""
        r = self.preset.shielded
        common = [
            f"--policy_path={policy}",
            f"--scenes={r.validation_scenes}",
            f"--starts={r.validation_starts}",
            f"--margins={exact_text(r.shield_margin)}",
            f"--time_limit_s={self.preset.time_limit_s}",
            f"--workers={self.cfg.workers}",
        ]
        first, second = out / "held_room", out / "turn_steps"
        self.sweep(
            first,
            [
                *common,
                f"--turn_steps={r.turn_steps}",
                f"--held_turns={r.sweep_held_turns}",
                f"--turn_rooms={r.sweep_turn_rooms}",
            ],
        )
        winner = read_best(first)
        steps, held, room = r.sweep_turn_steps, exact_text(winner.held_turn), winner.room_text
        round_two = shield_grid(exact_text(r.shield_margin), steps, held, room)
        if winner in round_two and not (second / winner.label / "results.json").exists():
            shutil.copytree(first / winner.label, second / winner.label, dirs_exist_ok=True)
        grid = [f"--turn_steps={steps}", f"--held_turns={held}", f"--turn_rooms={room}"]
        self.sweep(second, [*common, *grid])
        return read_best(second)

    def sweep(self, out: Path, flags: Sequence[str]) -> None:
        """``lab/sweep_shield.py`` with ``flags`` into ``out`` (resumable); run by this process,
        a Ray driver itself on the Ray backend (its settings' tasks on this process's Ray)."""
        sweep = [sys.executable, SWEEP_SCRIPT, *flags, *driver_flags(self.cfg.backend)]
        job = Job.of([*sweep, f"--output_dir={out}"], out.parent / "log.txt", out / ".swept")
        run_jobs([job])

    def drop_images(self, root: Path, new_root: Path) -> Path:
        """A copy of a dataset without the two full images (``lerobot-edit-dataset``), which O4
        does not read: BC and the demo mixing load only what they use. The copy's root."""

        marker = new_root.parent / f".{new_root.name}_copied"
        if not marker.exists():
            shutil.rmtree(new_root, ignore_errors=True)  # a copy cut off half-way
        names = json.dumps([DEPTH_KEY, SEMANTIC_KEY], separators=(",", ":"))
        edit = [
            BIN / "lerobot-edit-dataset",
            f"--repo_id=local/{root.name}",
            f"--root={root}",
            f"--new_repo_id=local/{new_root.name}",
            f"--new_root={new_root}",
            "--operation.type=remove_feature",
            f"--operation.feature_names={names}",
        ]
        self.submit(Job.of(edit, new_root.parent / "log.txt", marker))
        return new_root

    def _all_trajectories(self) -> int:
        return len(read_sidecar(self.expert_root))

    # ------------------------------------------------------------------ report
    def report(self) -> None:
        """Tables and charts of every finished stage, next to the thesis's figures."""
        from lab.report import write_report

        p = self.preset
        write_report(
            self.out,
            p.observation_sets,
            p.ablation_trajectories,
            p.trajectory_counts,
            self.bc_run("O4", self._all_trajectories()),
            preset=self.cfg.preset,
            starts_per_scene=p.eval_starts,
        )


def _from_bc_with_demos(bc: Path, demos: Path, bc_weight: float) -> list[str]:
    """uav-finetune's flags for BC+SAC from ``bc`` with the dataset ``demos`` mixed into every
    batch and a BC term of weight ``bc_weight`` on its rows."""
    return [
        f"--policy.path={bc}",
        f"--offline.repo_id=local/{demos.name}",
        f"--offline.root={demos}",
        f"--offline.bc_weight={bc_weight}",
    ]


def best_of(last: Path) -> Path:
    """The ``pretrained_model/`` of the best periodic evaluation of the uav-finetune run whose
    last one is ``last`` (``checkpoints/last/pretrained_model``)."""
    return last.parents[1] / "best" / last.name


def copy_models(models: dict[str, Path], out: Path) -> None:
    """Copy each ``{label: pretrained_model/}`` into ``out/<label>`` (what ``models/`` holds:
    config, weights and processors, no optimizer or training state)."""
    for label, model in models.items():
        shutil.copytree(model.resolve(), out / label, dirs_exist_ok=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``scripts/reproduce.py``."""
    from uav_lerobot.cli_args import parse_config

    cfg = parse_config(ReproduceConfig, sys.argv[1:] if argv is None else argv, prog="reproduce.py")
    repro = Reproduction(cfg)
    times_file = repro.out / "stage_times.json"
    times = json.loads(times_file.read_text()) if times_file.exists() else {}
    # A stopped run still adds the time its stage ran: SIGTERM unwinds like an exit, which
    # also stops the CLI running at the time (lab.jobs.run_command does on the way out).
    previous_handler = signal.signal(signal.SIGTERM, _exit_on_sigterm)
    try:
        with on_backend(cfg.backend, cfg.ray, cfg.workers):
            if not all(_run_stage(repro, stage, times, times_file) for stage in cfg.stage_list):
                return 1
    except RayBackendError as e:  # the cluster cannot be reached
        print(f"reproduce: error: {e}", file=sys.stderr)
        return 2
    finally:
        signal.signal(signal.SIGTERM, previous_handler)
    print(f"reproduce: outputs in {repro.out} (report: {repro.out / 'report'})")
    return 0


def _run_stage(repro: Reproduction, stage: str, times: dict[str, float], times_file: Path) -> bool:
    """Run ``stage``; whether it finished. Its wall time is added to ``times`` (written to
    ``times_file``) whether it finished, failed or was stopped, so a resumed stage records
    the sum over every invocation that ran it."""
    print(f"== stage {stage} ==", flush=True)
    start = time.perf_counter()
    finished = False
    try:
        getattr(repro, stage)()
        finished = True
    except (RuntimeError, ValueError) as err:
        print(f"reproduce: stage {stage} failed: {err}", file=sys.stderr)
    finally:
        elapsed = time.perf_counter() - start
        times[stage] = round(times.get(stage, 0.0) + elapsed, 1)
        repro.out.mkdir(parents=True, exist_ok=True)
        times_file.write_text(json.dumps(times, indent=2) + "\n")
        ending = "" if finished else " (not finished; counted in its total)"
        print(f"== stage {stage}: {elapsed:.0f} s{ending} ==", flush=True)
    return finished


def _exit_on_sigterm(signum: int, frame: object) -> None:
    """Turn SIGTERM into ``SystemExit(143)`` so the running stage's time is still recorded."""
    raise SystemExit(128 + signum)
