"""``uav-eval``'s configuration (a draccus dataclass) and its validation into a run plan."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from uav_lerobot.cli_args import comma_list
from uav_lerobot.envs.registration import TIME_LIMIT_S
from uav_lerobot.evaluation.metrics import DEFAULT_COVERAGE_TIMES, report_times
from uav_lerobot.evaluation.policies import PolicySpec, resolve_policies
from uav_lerobot.evaluation.runner import EpisodeJob, RunSettings
from uav_lerobot.experts.shield import ShieldConfig
from uav_lerobot.ray_cluster import RayArgs, check_backend
from uav_lerobot.scenes.catalog import TEST_SCENES, load_scene, scene_list
from uav_lerobot.scenes.spawns import evaluation_start_indices
from uav_lerobot.sim.spec import HULLS

CONTROLLERS = ("ideal", "quadrotor")


@dataclass
class PolicyArgs:
    """Which policies to evaluate (several are compared side by side)."""

    # Built-in baselines, comma-separated: frontier, window_frontier (memoryless), smooth
    # (smooth-turn frontier expert), random.
    # `--policy=frontier,random` works too.
    # Default: frontier when no --policy.path is given.
    name: str | None = None
    # LeRobot checkpoint folder(s) (`pretrained_model/` of type uav_bc or uav_sac); repeat the
    # flag or comma-separate to compare several.
    path: str | None = None
    # ONNX file(s) written by uav-export, flown with onnxruntime (labelled <file stem>.onnx);
    # repeat the flag or comma-separate for several.
    onnx: str | None = None


@dataclass
class EvalConfig:
    """Evaluate policies on the test floors with the thesis's protocol (15 positions x 4 yaws).

    Example: uav-eval --policy=frontier,random --scene=test_A,test_B,test_C --starts=60
    Flags may be spelled with dashes or underscores (--time-limit-s / --time_limit_s).
    --policy=X is short for --policy.name=X; --policy.path and --label may be repeated.
    Outputs: results.json/.csv/.md, episodes.csv, coverage_by_scene.png and
    visitation/<policy>__<scene>.png, and episodes.journal, from which --resume=true goes on
    after a cut-off run (see docs/evaluation.md).
    """

    policy: PolicyArgs = field(default_factory=PolicyArgs)
    # Names of the --policy.path checkpoints in results.json, tables and plots, comma-separated,
    # one per checkpoint in order (default: bc, sac or bc_sac, from the checkpoint's config and
    # the train_config.json beside it).
    label: str | None = None
    # Comma-separated scenes (catalog names, gen:<seed> or floor-plan .yaml paths); --scenes
    # is the same flag.
    scene: str = ",".join(TEST_SCENES)
    # Number of fixed evaluation starts per scene (default: all of them, 60 on the test floors);
    # fewer picks an evenly spread subset.
    starts: int | None = None
    # Output folder (default outputs/eval/<timestamp>).
    output_dir: str | None = None
    # Observation set of the baselines (O1..O8, default O4); checkpoints use their config's.
    observations: str | None = None
    # Flight controller: ideal (kinematic, the thesis's) or quadrotor (dynamic).
    controller: str = "ideal"
    # The drone's collision hull: box (the whole 0.55 x 0.55 x 0.10 m envelope, the default) or
    # cylinder (the 0.55 m disc inscribed in it, no corners; docs/simulator.md).
    hull: str = "box"
    # Episode time limit (s of sim time).
    time_limit_s: float = TIME_LIMIT_S
    # Fly on past the goal (coverage 0.8, the thesis's success) until a collision or the time
    # limit, so the coverage reached in the whole episode is reported, as the thesis's is;
    # success still means reaching the goal, and the outputs add the time to it (time_to_goal_s).
    continue_past_goal: bool = False
    # Comma-separated times (s) at which the mean coverage is reported (those <= the limit).
    coverage_times: str = ",".join(f"{t:g}" for t in DEFAULT_COVERAGE_TIMES)
    # Worker processes (1: run in this process); with --backend=ray and no --ray.address, the
    # CPUs of the Ray started on this machine.
    workers: int = 2
    # Where the episodes run: local (--workers processes on this machine) or ray (one Ray task
    # per episode on the cluster of --ray.address; needs `pip install 'uav-lerobot[ray]'`). The
    # outputs are the same either way.
    backend: str = "local"
    ray: RayArgs = field(default_factory=RayArgs)
    # Base seed; each episode's seed derives from it, the scene and the start index.
    seed: int = 0
    # Torch device of checkpoint policies.
    device: str = "cpu"
    # Frontier expert mode.
    frontier_mode: str = "standard"
    # The footprint shield, a safety filter on the drone's own map that every policy flies
    # through when --shield.margin is set (docs/shield.md); labels get "+shield...".
    shield: ShieldConfig = field(default_factory=ShieldConfig)
    # Draw every checkpoint policy's action from its distribution (seeded per episode) instead
    # of taking the deterministic one; labels get "+sampled". The baselines are unchanged.
    sample_actions: bool = False
    # Save every rollout into a LeRobot dataset with this repo id (all feature keys).
    record_repo_id: str | None = None
    # Root folder of that dataset (default: $HF_LEROBOT_HOME/<record_repo_id>, like uav-record).
    record_root: str | None = None
    # Append to an existing dataset there instead of refusing it.
    record_resume: bool = False
    # Go on from the episodes that a cut-off run with the same flags left in --output_dir (its
    # episodes.journal) and run only the rest; without it the run starts over.
    resume: bool = False
    # Show a progress bar.
    progress: bool = True

    def to_dict(self) -> dict[str, Any]:
        """The configuration as a JSON-ready dict."""
        return asdict(self)


@dataclass(frozen=True)
class EvalPlan:
    """A validated configuration: policies, scenes (by name: a floor-plan file's ``name:``),
    the start indices per scene and the jobs."""

    config: EvalConfig
    policies: tuple[PolicySpec, ...]
    scenes: tuple[str, ...]
    scene_files: dict[str, str]  # scene name -> what --scene gave for it (a name or a path)
    starts: dict[str, tuple[int, ...]]
    coverage_times: tuple[float, ...]
    output_dir: Path
    record_root: Path | None  # where the rollouts are recorded; None: no recording

    @property
    def jobs(self) -> list[EpisodeJob]:
        """Every (policy, scene, start) episode, policy-major."""
        return [
            EpisodeJob(p, scene, start)
            for p in range(len(self.policies))
            for scene in self.scenes
            for start in self.starts[scene]
        ]

    def run_settings(self) -> RunSettings:
        """What the workers need."""
        c = self.config
        return RunSettings(
            policies=self.policies,
            scene_files=tuple(self.scene_files.items()),
            controller=c.controller,
            hull=c.hull,
            time_limit_s=c.time_limit_s,
            coverage_times=self.coverage_times,
            seed=c.seed,
            device=c.device,
            record=self.record_root is not None,
            continue_past_goal=c.continue_past_goal,
        )


def _times(value: str) -> list[float]:
    try:
        return [float(t) for t in comma_list(value)]
    except ValueError as e:
        raise ValueError(f"--coverage_times must be comma-separated seconds, got {value!r}") from e


def _record_root(cfg: EvalConfig) -> Path:
    from uav_lerobot.data.recorder import default_root

    assert cfg.record_repo_id is not None
    root = Path(cfg.record_root) if cfg.record_root else default_root(cfg.record_repo_id)
    if (root / "meta" / "info.json").is_file() and not cfg.record_resume:
        raise ValueError(
            f"a dataset already exists at {root}: pass --record_resume=true to append to it, "
            "or choose another --record_repo_id/--record_root"
        )
    return root


def plan_evaluation(cfg: EvalConfig) -> EvalPlan:
    """Check ``cfg`` and resolve it; ``ValueError``/``FileNotFoundError`` say what is wrong."""
    if cfg.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {cfg.workers}")
    if not cfg.time_limit_s > 0:
        raise ValueError(f"--time_limit_s must be > 0, got {cfg.time_limit_s}")
    check_backend(cfg.backend, cfg.ray)
    if cfg.controller not in CONTROLLERS:
        raise ValueError(
            f"--controller must be one of {', '.join(CONTROLLERS)}, got {cfg.controller!r}"
        )
    if cfg.hull not in HULLS:
        raise ValueError(f"--hull must be one of {', '.join(HULLS)}, got {cfg.hull!r}")
    if cfg.record_root is not None and cfg.record_repo_id is None:
        raise ValueError("--record_root needs --record_repo_id")
    if cfg.resume and cfg.output_dir is None:
        raise ValueError("--resume needs --output_dir: the folder of the run to go on from")
    if cfg.resume and cfg.record_repo_id is not None:
        raise ValueError(
            "--resume does not go with --record_repo_id (the episodes taken from the journal "
            "have no frames to record): record with a run that starts over"
        )
    names = comma_list(cfg.policy.name)
    paths = comma_list(cfg.policy.path)
    onnx_files = comma_list(cfg.policy.onnx)
    policies = resolve_policies(
        names or ([] if paths or onnx_files else ["frontier"]),
        paths,
        cfg.observations,
        cfg.frontier_mode,
        shield=cfg.shield if cfg.shield.on else None,
        sample_actions=cfg.sample_actions,
        labels=comma_list(cfg.label),
        onnx_files=onnx_files,
    )
    scene_files: dict[str, str] = {}
    starts = {}
    for given in dict.fromkeys(scene_list(cfg.scene)):
        plan = load_scene(given)
        scene = plan.name
        if scene in scene_files:
            raise ValueError(
                f"--scene names {scene!r} twice ({scene_files[scene]} and {given}): each "
                "scene needs its own name (a floor-plan file's name: field)"
            )
        scene_files[scene] = given
        if plan.evaluation_starts is None:
            raise ValueError(f"scene '{scene}' has no fixed evaluation starts")
        total = len(plan.evaluation_starts.poses())
        n = total if cfg.starts is None else cfg.starts
        if not 1 <= n <= total:
            raise ValueError(f"--starts must be between 1 and {total} for scene '{scene}', got {n}")
        starts[scene] = tuple(evaluation_start_indices(total, n))
    scenes = tuple(scene_files)
    if not scenes:
        raise ValueError("--scene is empty")
    output_dir = Path(cfg.output_dir or Path("outputs/eval") / time.strftime("%Y%m%d-%H%M%S"))
    record_root = None
    if cfg.record_repo_id is not None:
        record_root = _record_root(cfg)
    return EvalPlan(
        config=cfg,
        policies=tuple(policies),
        scenes=scenes,
        scene_files=scene_files,
        starts=starts,
        coverage_times=report_times(_times(cfg.coverage_times), cfg.time_limit_s),
        output_dir=output_dir,
        record_root=record_root,
    )
